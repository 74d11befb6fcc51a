"""Progress bars in a log: plain lines, no carriage returns, a few at most."""

from sumo_net import progress
from sumo_net.progress import progress_bar


def run_bar(steps: int) -> None:
    bar = progress_bar(steps, "WORK", "it")
    for step in range(steps):
        bar.update()
        bar.set_postfix(step=step)  # refreshes: tqdm would redraw a frame each time
    bar.close()


def test_a_log_gets_a_first_and_a_last_line_without_carriage_returns(capsys, monkeypatch):
    monkeypatch.setattr(progress, "LOG_INTERVAL", 3600.0)
    run_bar(500)
    log = capsys.readouterr().err
    assert "\r" not in log
    first, last = log.splitlines()
    assert first.startswith("WORK:   0%") and "0/500" in first
    assert last.startswith("WORK: 100%") and "500/500" in last and "step=499" in last


def test_a_log_gets_a_line_per_interval(capsys, monkeypatch):
    monkeypatch.setattr(progress, "LOG_INTERVAL", 0.0)
    run_bar(5)
    lines = capsys.readouterr().err.splitlines()
    assert 5 <= len(lines) <= 12 and all("/5 " in line for line in lines)


def test_a_disabled_bar_writes_nothing(capsys):
    bar = progress_bar(3, "WORK", "it", disable=True)
    bar.update(3)
    bar.close()
    assert capsys.readouterr().err == ""
