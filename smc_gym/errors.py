"""The one error base of the project: every error a user can fix, or a run that failed for a reason
outside the code (a dead worker, a full disk), derives from :class:`UserError`.

The CLIs (:func:`smc_gym.parallel.cli_main`) turn a :class:`UserError` into one line on stderr,
``error: <message>``, and exit status 2; any other exception is a bug and keeps its traceback.
Its children, each defined beside the code that raises it:

- :class:`smc_gym.config_io.ConfigError` (also a ValueError): a config, argument or parameter is invalid;
  :class:`smc_gym.tuning.study.TuneError` is one;
- :class:`smc_gym.output.OutputError`: the output folder cannot take the outputs;
- :class:`smc_gym.parallel.WorkerDied`: a worker process (local or Ray) died;
- :class:`smc_gym.leaderboard.plan.EvalError`: the evaluator's bad input or failed run;
- :class:`PolicyUnavailable` (also a FileNotFoundError; also ``smc_gym.policies.PolicyUnavailable``): a
  policy's files are missing;
- :class:`smc_gym.rl.seed_folder.RunFailed`: a training seed failed.
"""
from __future__ import annotations

import errno

__all__ = ["DISK_ERRNOS", "PolicyUnavailable", "UserError", "disk_error"]


class UserError(Exception):
    """A problem the user can fix, or a failed run; the message is one line saying what and what is allowed."""


class PolicyUnavailable(UserError, FileNotFoundError):
    """A registered policy cannot be built because its files (e.g. a trained agent's model.zip) are
    missing; the evaluator skips it with a notice. Here, under both the registry (:mod:`smc_gym.policies`)
    and the agent family (:mod:`smc_gym.policies.actor`), which raise it."""


#: errno values that mean "the disk cannot take the outputs": full, over quota, read-only, I/O error
DISK_ERRNOS = frozenset(getattr(errno, n) for n in ("ENOSPC", "EDQUOT", "EROFS", "EIO") if hasattr(errno, n))


def disk_error(exc: BaseException) -> str | None:
    """The one-line message for an OSError of :data:`DISK_ERRNOS` (any other exception: None)."""
    if not isinstance(exc, OSError) or exc.errno not in DISK_ERRNOS:
        return None
    where = f": {exc.filename}" if exc.filename else ""
    return f"cannot write{where} ({exc.strerror or errno.errorcode.get(exc.errno, exc.errno)})"
