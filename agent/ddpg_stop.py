"""When DDPG's training stops, and what the log says of it: the stop rule over the greedy checks.

After every round of training episodes a greedy check runs from each start speed
(`agent.greedy.greedy_batch`; log rows, 1-based, are the checks). The rule, in `DDPGConfig`'s terms:

- **solved**: every start has had its own streak of greedy successes over `success_streak` training
  episodes, i.e. `in_checks(success_streak)` checks in a row (a streak per start; the starts need not
  hold theirs at the same checks). With one start this is a streak of all starts, the rule before;
  with several, a streak of all-start successes at once seldom comes (`make train`'s three starts
  never had 20 in 300 episodes on one ego), since the failures of the three fall on different checks.
- **patience**: once solved, training goes on until the checks of `patience` training episodes bring
  no better all-start success (the best: the highest mean greedy return among the checks where every
  start succeeded, `best_episode`), or `max_episodes` training episodes have run.

Both stay in training episodes, their unit before there were several egos: a check follows a round
of `n_envs` episodes, so k episodes are ⌈k / n_envs⌉ checks (`in_checks`); with one ego, one each.
`stop_reason` says in words which of these ended a run.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from sumo_net.ranges import MS_TO_KMH

if TYPE_CHECKING:
    from agent.ddpg import DDPGConfig


def solved_episode(greedy_success: list[bool], streak: int) -> int | None:
    """The 1-based check that starts the first run of `streak` consecutive successes, or None."""
    run = 0
    for episode, ok in enumerate(greedy_success, start=1):
        run = run + 1 if ok else 0
        if run == streak:
            return episode - streak + 1
    return None


def start_successes(log: list[dict[str, Any]]) -> list[list[bool]]:
    """Each start's greedy verdicts over the checks (`greedy_start_success`, "S" or "F" per start)."""
    if not log:
        return []
    starts = len(log[0]["greedy_start_success"])
    return [[row["greedy_start_success"][s] == "S" for row in log] for s in range(starts)]


def solved(log: list[dict[str, Any]], streak: int) -> int | None:
    """The check that starts the streak with which the last start completed its own `streak` greedy
    successes in a row (the rule is then met at that check + `streak` − 1), or None."""
    firsts = [solved_episode(successes, streak) for successes in start_successes(log)]
    if not firsts or None in firsts:
        return None
    return max(firsts)


def best_episode(log: list[dict[str, Any]], partial: bool = False) -> int | None:
    """The check (1-based) whose greedy run succeeded from every start with the highest mean return
    (the first on ties); `partial` (checks of every road, `DDPGConfig.greedy_roads`): the check with
    the most successful starts, then the highest mean return, success everywhere or not."""
    successes = [row for row in log if partial or row["greedy_success"]]
    if not successes:
        return None

    def key(row: dict[str, Any]) -> tuple[int, float, int]:
        return (row["greedy_successes"] if partial else 0, row["greedy_return"], -row["episode"])

    return max(successes, key=key)["episode"]


def episodes_run(log: list[dict[str, Any]]) -> int:
    """Training episodes so far (the last row's `episodes`)."""
    return log[-1]["episodes"] if log else 0


def in_checks(episodes: int, config: DDPGConfig) -> int:
    """Greedy checks that cover `episodes` training episodes: ⌈episodes / n_envs⌉ (0 stays 0)."""
    return -(-episodes // config.n_envs)


def finished(log: list[dict[str, Any]], config: DDPGConfig) -> bool:
    """Training ends at `max_episodes`, or once solved and `patience` episodes' checks past the best."""
    if episodes_run(log) >= config.max_episodes:
        return True
    streak, first = streak_checks(config), solved_check(log, config)
    if first is None:
        return False
    met = first + streak - 1
    best = best_episode(log, config.every_road) or 0
    return len(log) - max(best, met) >= in_checks(config.patience, config)


def longest_streaks(log: list[dict[str, Any]]) -> list[int]:
    """Each start's longest run of consecutive greedy successes."""
    longest = []
    for successes in start_successes(log):
        run = best = 0
        for ok in successes:
            run = run + 1 if ok else 0
            best = max(best, run)
        longest.append(best)
    return longest


def streak_checks(config: DDPGConfig) -> int:
    """Checks in a row the stop rule needs: `in_checks(success_streak)` per start; 1 with checks of
    every road (`greedy_roads = "every"`), where one check is already every road from every start."""
    return 1 if config.every_road else in_checks(config.success_streak, config)


def solved_check(log: list[dict[str, Any]], config: DDPGConfig) -> int | None:
    """`solved` with `config`'s streak in checks (`streak_checks`); with checks of every road, the
    first check where every road succeeded from every start."""
    if config.every_road:
        return next((row["episode"] for row in log if row["greedy_success"]), None)
    return solved(log, streak_checks(config))


def stop_reason(log: list[dict[str, Any]], config: DDPGConfig, speeds: tuple[float, ...]) -> str:
    """What ended the run and which actor it keeps, in words (`speeds`: the greedy starts, m/s)."""
    every = config.every_road
    streak, first, best = streak_checks(config), solved_check(log, config), best_episode(log, every)
    starts = ", ".join(f"{MS_TO_KMH * v:.0f} km/h" for v in speeds)
    done = f"{episodes_run(log)} training episodes, {len(log)} greedy checks from {starts}"
    kept = f"the policy is the actor of check {best}, the best success from every start"
    if best is None:
        kept = "no check succeeded from every start, so the policy is the last actor"
    if every:
        return _every_road_reason(log, config, done, first, best)
    if first is None:
        pairs = zip(speeds, longest_streaks(log), strict=True)
        longest = ", ".join(f"{MS_TO_KMH * v:.0f} km/h {n}" for v, n in pairs)
        return (f"{done}; the stop rule never fired: not every start had {streak} greedy successes "
                f"in a row ({config.success_streak} episodes' checks; longest per start: {longest}); "
                f"{kept}")  # fmt: skip
    met = first + streak - 1
    patient = len(log) - max(best or 0, met) >= in_checks(config.patience, config)
    end = "patience" if patient else "max_episodes"
    return (f"{done}; solved at check {met}: every start had {streak} greedy successes in a row "
            f"(the last streak from check {first}); stopped by {end}; {kept}")  # fmt: skip


def _every_road_reason(
    log: list[dict[str, Any]], config: DDPGConfig, done: str, first: int | None, best: int | None
) -> str:
    """`stop_reason` with checks of every road (`greedy_roads = "every"`)."""
    cases = len(log[0]["greedy_start_success"]) if log else 0
    most = max((row["greedy_successes"] for row in log), default=0)
    kept_successes = log[best - 1]["greedy_successes"] if best else 0
    kept = (f"the policy is the actor of check {best}, the most successes of the {cases} roads × "
            f"starts ({kept_successes}), then the best mean return")  # fmt: skip
    if first is None:
        return (f"{done} on every road; the stop rule never fired: no check succeeded on all {cases} "
                f"roads × starts (at most {most}); {kept}")  # fmt: skip
    patient = len(log) - max(best or 0, first) >= in_checks(config.patience, config)
    end = "patience" if patient else "max_episodes"
    return (f"{done} on every road; solved at check {first}: all {cases} roads × starts succeeded; "
            f"stopped by {end}; {kept}")  # fmt: skip
