"""smc_gym.bench's table: a ratio row is met at ratio >= target, a time row (``at_most``) at ours <= target."""
from smc_gym.bench import to_markdown


def _row(what, ours, ratio, target, **kw):
    return dict(what=what, ours=ours, reference="-", ref=None, ratio=ratio, target=target, **kw)


def test_targets_on_the_ratio_and_on_a_time():
    rows = [_row("ratio met", 5.0, 0.5, 0.45, why="unused"), _row("ratio short", 5.0, 0.4, 0.45, why="libm-bound"),
            _row("time met", 55.0, None, 60.0, at_most=True), _row("time over", 95.0, None, 60.0, at_most=True),
            _row("no target", 566.0, None, None)]
    lines = {line.split(" | ")[0][2:]: line for line in to_markdown(rows, 1).splitlines() if line.startswith("| ")}
    # a row short of its target keeps its reason; a met row shows none
    assert lines["ratio met"].endswith("| >= 0.45 | yes |  |")
    assert lines["ratio short"].endswith("| >= 0.45 | NO | libm-bound |")
    assert lines["time met"].endswith("| - | <= 60.00 | yes |  |")
    assert lines["time over"].endswith("| <= 60.00 | NO | not diagnosed |")
    assert lines["no target"].endswith("| - | - | - |  |")
