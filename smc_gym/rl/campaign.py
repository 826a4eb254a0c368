"""``python -m smc_gym.rl.campaign``: train every missing (agent, seed) piece of the RL campaign, resumably.

Usage::

    python -m smc_gym.rl.campaign [--campaign FILE] [--agents ppo,sac] [--seeds 0,1] [--max-pieces N]
                                  [--dry-run] [--install] [--search-commands]

The campaign (default configs/campaign.yaml) declares the track, the training budget [control periods],
the seeds, the search budget, the agents (configs/agents/<agent>.yaml, or config paths) and the staging
folder ``out``. Every agent's config must declare the campaign's protocol: ``train_split: train``,
``eval_split: validation``, the campaign's ``track`` and ``n_timesteps`` = its ``budget`` (a one-line
error naming the field otherwise, before anything is trained).

A piece is (agent, seed): trained by ``python -m smc_gym.train --algo A [--residual B | --config FILE] --seed
K --out <out>/<agent>`` (the exact command, in the piece's command.txt and printed) into
``<out>/<agent>/seed-<K>/``. A piece is *done* when its train_info.json records the sha256 of the resolved
config (:meth:`~smc_gym.rl.config.AgentConfig.config_hash`) that the campaign would train now; done pieces are
skipped, *stale* ones (another config hash) retrained with ``--force``, *missing* ones trained. Pieces run one
at a time in seed-major order (seed 0 of every agent, then seed 1, ...), each installed as soon as it finishes
(:mod:`smc_gym.rl.seed_folder`: a kill leaves the old piece or the new one), so a session can run some pieces,
commit them and leave the rest to the next. Each piece's state is read again just before it trains, so a
second campaign process on other seeds (``--seeds 4,3``) never makes one retrain a piece the other finished.
``--max-pieces N`` stops after N trained pieces; ``--dry-run`` prints every piece's state and command and
trains nothing.
``--install`` installs every finished agent from the staging folder as ``agents/<agent>/`` (the folder
holding ``out``; the whole agent folder swapped in one step, ``default_seed.txt`` the seed with the best
validation score) and deletes its staged folder; installed pieces count as done.
``--search-commands`` prints each agent's ``python -m smc_gym.tune_agent`` command at the campaign's one
search budget (the same trials x control periods for every algorithm; the configs select on
validation, so the search's objective is the validation mean RMSE) into ``<out>/search/<agent>/``.

Output lines (stdout): ``<state> <agent> seed <K>: <command>`` per piece, state one of done, stale,
missing, trained. Bad input: exit 2 and one line; signals: 128 + N (:func:`smc_gym.parallel.cli_main`).
"""
from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..config_io import CONFIG_DIR, ConfigError, load_yaml, resolve_config
from ..provenance import portable_command

__all__ = ["Campaign", "Piece", "install", "install_dir", "load_campaign", "main", "pieces", "run"]

KEYS = ("track", "budget", "seeds", "search", "agents", "out")
SEARCH_KEYS = ("trials", "control_periods", "evaluations")


@dataclass(frozen=True)
class Campaign:
    """configs/campaign.yaml, checked."""

    track: str
    budget: int  #: [control periods] per (agent, seed)
    seeds: tuple[int, ...]
    search: dict[str, int]  #: trials, control_periods [per trial], evaluations
    agents: tuple[str, ...]  #: agent config names or paths
    out: str  #: staging folder


def _int(value: Any, where: str, low: int, high: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise ConfigError(f"{where}={value!r}: expected an integer in {low}..{high}")
    return value


def load_campaign(path: str | Path | None = None) -> Campaign:
    """The campaign file (default configs/campaign.yaml), checked (one-line ConfigErrors naming the key)."""
    path = Path(path) if path is not None else CONFIG_DIR / "campaign.yaml"
    data = load_yaml(path)
    w = path.name
    if not isinstance(data, dict) or sorted(data) != sorted(KEYS):
        got = ", ".join(map(str, data)) if isinstance(data, dict) else repr(data)
        raise ConfigError(f"{w}: expected exactly the keys {', '.join(KEYS)}, got {got}")
    from ..tracks import track_names

    if data["track"] not in track_names():
        raise ConfigError(f"{w}: track={data['track']!r}: allowed: {', '.join(track_names())}")
    seeds = data["seeds"]
    if not isinstance(seeds, list) or not seeds or len(set(map(str, seeds))) != len(seeds):
        raise ConfigError(f"{w}: seeds={seeds!r}: expected a list of distinct integers")
    search = data["search"]
    if not isinstance(search, dict) or sorted(search) != sorted(SEARCH_KEYS):
        raise ConfigError(f"{w}: search: expected the keys {', '.join(SEARCH_KEYS)}, got {search!r}")
    agents = data["agents"]
    if not isinstance(agents, list) or not agents or not all(isinstance(a, str) and a for a in agents):
        raise ConfigError(f"{w}: agents={agents!r}: expected a list of agent config names or paths")
    if not isinstance(data["out"], str) or not data["out"].strip():
        raise ConfigError(f"{w}: out={data['out']!r}: expected a folder")
    folder = path.parent
    resolved = tuple(str(folder / a) if a.endswith(".yaml") and (folder / a).is_file() else a for a in agents)
    return Campaign(track=data["track"], budget=_int(data["budget"], f"{w}: budget", 1, 10**11),
                    seeds=tuple(_int(s, f"{w}: seeds", 0, 2**32 - 1) for s in seeds),
                    search={k: _int(search[k], f"{w}: search.{k}", 1, 10**11) for k in SEARCH_KEYS},
                    agents=resolved, out=data["out"])


@dataclass(frozen=True)
class Piece:
    """One (agent, seed) of the campaign: its train command line and its state."""

    agent: str
    seed: int
    argv: tuple[str, ...]  #: after ``python -m smc_gym.train``
    folder: Path
    config_hash: str
    state: str  #: done, stale or missing
    spec: str = ""  #: the campaign's entry for the agent (a config name or path)

    @property
    def command(self) -> str:
        """The exact command, runnable from the current folder (its --out kept; the piece's command.txt
        has the project's ``--out DIR``)."""
        return portable_command("python -m smc_gym.train", list(self.argv), outputs=())


def check_agent(cfg, campaign: Campaign, where: str) -> None:
    """An agent config trains the campaign's protocol: train split, validation selection, track, budget."""
    want = {"train_split": "train", "eval_split": "validation", "track": campaign.track,
            "n_timesteps": campaign.budget}
    for key, value in want.items():
        if getattr(cfg, key) != value:
            raise ConfigError(f"{where}: {key}={getattr(cfg, key)!r}: the campaign needs {value!r}")


def _argv(agent: str, cfg, seed: int, out: Path, force: bool) -> list[str]:
    from .config import agent_config_names

    argv = ["--algo", cfg.algo]
    if agent in agent_config_names() and agent == cfg.name:  # configs/agents/<agent>.yaml: train's default
        argv += ["--residual", cfg.residual] if cfg.residual else []
    else:
        argv += ["--config", agent]
    return argv + ["--seed", str(seed), "--out", out.as_posix(), "--no-progress"] + (["--force"] if force else [])


def install_dir(campaign: Campaign) -> Path:
    """Where ``--install`` puts a finished agent: the folder holding ``out`` (``agents/protocol`` ->
    ``agents``, where make_policy and the leaderboard find agents)."""
    return Path(campaign.out).parent


def _recorded_hash(folder: Path) -> str | None:
    """The config sha256 a seed folder's train_info.json records (None: no readable record)."""
    try:
        return json.loads((folder / "train_info.json").read_text(encoding="utf-8")).get("config_sha256")
    except (OSError, ValueError, AttributeError):
        return None


def pieces(campaign: Campaign, agents: Sequence[str] | None = None, seeds: Sequence[int] | None = None) -> list[Piece]:
    """Every (agent, seed) of the campaign (or of ``agents`` x ``seeds``, which must belong to it), seed-major."""
    from .config import load_agent_config

    agents = list(agents) if agents is not None else list(campaign.agents)
    seeds = list(seeds) if seeds is not None else list(campaign.seeds)
    for a in agents:
        if a not in campaign.agents:
            raise ConfigError(f"--agents {a!r}: not in the campaign; allowed: {', '.join(campaign.agents)}")
    for s in seeds:
        if s not in campaign.seeds:
            raise ConfigError(f"--seeds {s}: not in the campaign; allowed: {', '.join(map(str, campaign.seeds))}")
    configs = {}
    for a in agents:
        cfg = load_agent_config(a)
        check_agent(cfg, campaign, str(resolve_config("agents", a).name))
        configs[a] = cfg
    out = []
    for seed in seeds:
        for a in agents:
            cfg = configs[a].replace(seed=seed)
            folder = Path(campaign.out) / cfg.name / f"seed-{seed}"
            digest = cfg.config_hash()
            installed = install_dir(campaign) / cfg.name / f"seed-{seed}"
            state = "missing"
            if folder.exists():
                state = "done" if _recorded_hash(folder) == digest else "stale"
            elif installed.exists():  # installed by --install: done there, or stale (retrained into out)
                if _recorded_hash(installed) == digest:
                    folder, state = installed, "done"
                else:
                    state = "stale"
            argv = _argv(a, cfg, seed, Path(campaign.out) / cfg.name, force=state == "stale")
            out.append(Piece(cfg.name, seed, tuple(argv), folder, digest, state, a))
    return out


def install(campaign: Campaign, agents: Sequence[str] | None = None) -> list[str]:
    """Install every finished agent of the campaign (or of ``agents``) as ``install_dir/<agent>/``: its
    seed folders (staged or already installed) and ``default_seed.txt`` = the seed with the best validation
    checkpoint (train_info.json: the fewest validation episodes ended by a limit, then ``best_score``; ties:
    the lowest seed), the whole agent folder swapped in one
    step (an :class:`~smc_gym.output.OutputSet` unit: a kill leaves the old agent folder or the new one);
    then the staged folder is deleted. A ConfigError before anything changes when a piece is missing or
    stale. Returns one line per agent."""
    import shutil

    from ..output import OutputSet
    from .seed_folder import _read_tree

    todo = pieces(campaign, agents)
    by_agent: dict[str, list[Piece]] = {}
    for piece in todo:
        by_agent.setdefault(piece.agent, []).append(piece)
    for name, ps in by_agent.items():
        left = [f"{p.seed} ({p.state})" for p in ps if p.state != "done"]
        if left:
            raise ConfigError(f"--install: agent {name}: seeds {', '.join(left)} not trained; run "
                              f"python -m smc_gym.rl.campaign --agents {name} first")
    dest = install_dir(campaign)
    lines = []
    for name, ps in by_agent.items():
        infos = {p.seed: json.loads((p.folder / "train_info.json").read_text(encoding="utf-8")) for p in ps}
        scores = {k: float(i["best_score"]) for k, i in infos.items()}
        failed = {k: int(i.get("best_eval", {}).get("validation/failed", 0)) for k, i in infos.items()}
        default = min(scores, key=lambda k: (failed[k], scores[k], k))
        with OutputSet(dest, tool="campaign", targets=[f"{name}/"], units=[name], manifest=False) as o:
            for p in ps:
                for rel, data in _read_tree(p.folder).items():
                    o.write_bytes(f"{name}/seed-{p.seed}/{rel}", data)
            o.write_text(f"{name}/default_seed.txt", f"{default}\n")
            o.commit()
        staged = Path(campaign.out) / name
        if staged.is_dir():
            shutil.rmtree(staged)
        lines.append(f"installed {name}: seeds {', '.join(str(p.seed) for p in ps)} -> {(dest / name).as_posix()} "
                     f"(default seed {default}: best validation score {scores[default]:.4g})")
    out = Path(campaign.out)
    if out.is_dir() and not any(out.iterdir()):
        out.rmdir()
    return lines


def search_commands(campaign: Campaign, agents: Sequence[str] | None = None) -> list[str]:
    """The hyperparameter search of every agent at the campaign's one search budget (trials x control
    periods, evaluations), seed 0, each into ``<out>/search/<agent>/`` (python -m smc_gym.tune_agent)."""
    from .config import load_agent_config

    out = []
    for a in agents if agents is not None else campaign.agents:
        cfg = load_agent_config(a)
        s = campaign.search
        argv = ["--algo", cfg.algo, "--config", a, "--trials", str(s["trials"]), "--timesteps",
                str(s["control_periods"]), "--evaluations", str(s["evaluations"]), "--seed", "0",
                "--out", (Path(campaign.out) / "search" / cfg.name).as_posix()]
        out.append(portable_command("python -m smc_gym.tune_agent", argv, outputs=()))
    return out


def build_parser() -> argparse.ArgumentParser:
    from ..cli import Parser

    p = Parser(prog="python -m smc_gym.rl.campaign",
               description="Train every missing (agent, seed) piece of the RL campaign (configs/campaign.yaml).")
    p.add_argument("--campaign", metavar="FILE", help="campaign file (default configs/campaign.yaml)")
    p.add_argument("--agents", metavar="LIST", help="comma-separated agents of the campaign (default: all)")
    p.add_argument("--seeds", metavar="LIST", help="comma-separated seeds of the campaign (default: all)")
    p.add_argument("--max-pieces", type=int, metavar="N", help="stop after N trained pieces (default: all)")
    p.add_argument("--dry-run", action="store_true", help="print every piece's state and command; train nothing")
    p.add_argument("--install", action="store_true",
                   help="install every finished agent from the staging folder as agents/<agent>/ (default seed: "
                        "the best validation score); train nothing")
    p.add_argument("--search-commands", action="store_true",
                   help="print each agent's hyperparameter search command at the campaign's search budget; train nothing")
    return p


def run(argv: Sequence[str] | None = None) -> list[Piece]:
    """Parse, list the pieces and train the missing and stale ones (up to --max-pieces); returns the pieces
    trained. Raises ConfigError on bad input before anything is trained."""
    from . import train as train_cli
    from .train import parse_seeds

    args = build_parser().parse_args(list(sys.argv[1:] if argv is None else argv))
    if args.max_pieces is not None and not 1 <= args.max_pieces <= 10_000:
        raise ConfigError(f"--max-pieces {args.max_pieces}: allowed 1..10000")
    campaign = load_campaign(args.campaign)
    agents = [a for a in args.agents.split(",") if a] if args.agents is not None else None
    seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    if args.search_commands:
        for line in search_commands(campaign, agents):
            print(line, flush=True)
        return []
    if args.install:
        for line in install(campaign, agents):
            print(line, flush=True)
        return []
    todo = pieces(campaign, agents, seeds)
    trained: list[Piece] = []
    for piece in todo:
        if piece.state == "done" or args.dry_run or (args.max_pieces is not None and len(trained) >= args.max_pieces):
            print(f"{piece.state} {piece.agent} seed {piece.seed}: {piece.command}", flush=True)
            continue
        now = pieces(campaign, [piece.spec], [piece.seed])[0]  # another campaign process may have trained it
        if now.state == "done":
            print(f"done {piece.agent} seed {piece.seed}: {piece.command}", flush=True)
            continue
        train_cli.run(list(now.argv))
        trained.append(piece)
        print(f"trained {piece.agent} seed {piece.seed}: {piece.command}", flush=True)
    return trained


def main(argv: Sequence[str] | None = None) -> int:
    """The CLI (:func:`smc_gym.parallel.cli_main`): 0, 2 on bad input (one line), 128 + N for signal N."""
    from ..parallel import cli_main

    return cli_main(lambda: (run(argv), 0)[1])


if __name__ == "__main__":
    sys.exit(main())
