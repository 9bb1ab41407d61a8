"""The plant fit's parts on their own: the replay API, the search space, the figures' penalties, the
sensitivity ranking, the journal a fit resumes from, and the command's refusals of bad input."""

from __future__ import annotations

import json
import math
import subprocess
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from bench.fit.figures import MISSING_PENALTY, Figure, loss
from bench.fit.optimise import Journal, Record, SearchSettings, candidate_key, search
from bench.fit.sensitivity import local_box, rank
from bench.fit.space import Dimension, Space, physical_dimensions
from emulator import plant_param_ranges, valve_layouts
from emulator.replay import Replay, ReplayError
from protocol.constants import Mode
from tests.helpers.processes import ENV, bench_argv


def test_a_replay_runs_the_board_on_its_plant_tick_by_tick() -> None:
    replay = Replay({"initial": {"position_mm": 60.0}})
    replay.write({"POSITION_SETPOINT": 80.0, "MODE": int(Mode.POSITION)})
    samples = replay.run(300)
    assert [t for t, _ in samples] == list(range(300))
    assert replay.tick == 300
    final_mm = samples[-1][1].position_counts * 0.01
    assert 75.0 < final_mm < 90.0  # the board's position loop (uncalibrated: power-up registers) moved it
    replay.reset()
    assert replay.plant.position_mm == pytest.approx(60.0)
    with pytest.raises(ReplayError, match="POSITION_SETPOINT"):
        replay.write({"POSITION_SETPOINT": 1e6})
    with pytest.raises(ValueError, match=r"cylinder\.bore_mm"):
        Replay({"cylinder": {"bore_mm": -1.0}})


def test_a_replay_on_the_c_plant_gives_the_python_plants_samples_bit_for_bit() -> None:
    """The fit evaluates candidates on either implementation (``$PNEUMO_EMULATOR_PLANT_IMPL``): a
    candidate's figures must not depend on which; one with the supply mechanisms and valve armatures on."""
    params = {
        "initial": {"position_mm": 60.0},
        "valves": {"opening_time_1_s": 0.004, "closing_time_2_s": 0.003},
        "supply": {"line_conductance_1_dm3_s_bar": 2.0, "line_volume_1_cm3": 40.0},
    }
    runs = {}
    for impl in ("python", "c"):
        replay = Replay(params, plant_impl=impl)
        replay.write({"POSITION_SETPOINT": 140.0, "MODE": int(Mode.POSITION)})
        runs[impl] = replay.run(200)
        assert type(replay.plant).__name__ == ("CPhysicalPlant" if impl == "c" else "PhysicalPlant")
    assert runs["c"] == runs["python"]
    assert runs["c"][-1][1].position_counts != runs["c"][0][1].position_counts  # the rod moved


def test_the_space_maps_the_unit_cube_onto_the_physical_ranges() -> None:
    dims = physical_dimensions()
    names = {d.name for d in dims}
    assert names >= {r.name for r in plant_param_ranges()}
    layout = next(d for d in dims if d.name == "valves.layout")
    assert set(layout.choices) == set(valve_layouts())
    for d in dims:
        if d.scale == "choice":
            continue
        assert d.value(0.0) == pytest.approx(d.low) and d.value(1.0) == pytest.approx(d.high)
        assert d.unit(d.value(0.37)) == pytest.approx(0.37)
    log = Dimension("x", 0.01, 1.0, "log")
    assert log.value(0.5) == pytest.approx(0.1)
    assert log.unit(0.0) == 1.0  # a restriction of 0 (none) starts at the least restricting end
    with pytest.raises(ValueError, match="within its physical range"):
        physical_dimensions(["friction.static_n"], narrow={"friction.static_n": (0.1, 5.0)})
    # the couplings: Coulomb friction never above the static friction
    space = Space((Dimension("friction.static_n", 1.0, 15.0), Dimension("friction.coulomb_n", 0.5, 12.0)), {})
    tables = space.overrides([0.0, 1.0])
    assert tables["friction"]["coulomb_n"] == tables["friction"]["static_n"] == 1.0


def test_a_figure_costs_one_at_its_tolerance_and_a_missing_one_costs_most() -> None:
    assert Figure("a", 1.3, 1.0, 0.3, "relative").penalty() == pytest.approx(
        (math.log(1.3) / math.log(1.3)) ** 2
    )
    assert Figure("a", 1.3, 1.0, 0.3, "relative").within
    assert not Figure("a", 0.69, 1.0, 0.3, "relative").within
    assert Figure("b", 6.0, 5.0, 5.0, "at_most").penalty() == pytest.approx(0.04)
    assert Figure("b", 4.0, 5.0, 5.0, "at_most").penalty() == 0.0
    assert Figure("c", math.inf, 1.0, 0.3, "relative").penalty() == MISSING_PENALTY
    assert Figure("d", 0.0, 1.0, 0.0, "true").penalty() == 1.0
    held = Figure("e", 9.0, 1.0, 0.1, "relative", role="held_out")
    assert loss([Figure("a", 1.0, 1.0, 0.3, "relative"), held]) == 0.0


def test_the_sensitivity_ranking_finds_the_parameters_a_response_depends_on() -> None:
    rng = np.random.default_rng(4)
    points = [{"a": float(x), "b": float(y), "c": float(z)} for x, y, z in rng.random((200, 3))]
    # depends strongly on a, weakly and not monotonically on b, not at all on c
    responses = [10.0 * p["a"] + 0.5 * math.cos(6.0 * p["b"]) for p in points]
    ranking = rank(points, responses, threshold=1.0)
    assert ranking[0].name == "a"
    by = {s.name: s for s in ranking}
    assert by["a"].determined and not by["c"].determined
    assert by["a"].share > 0.8 and by["c"].share < 0.05
    assert by["b"].effect > by["c"].effect
    box = local_box({"a": 2.0, "b": 0.0, "n": "x"}, 0.1, 16, seed=1, bounds={"a": (1.9, 2.05)})
    assert all(1.9 <= p["a"] <= 2.05 and -0.1 <= p["b"] <= 0.1 and p["n"] == "x" for p in box)


def test_a_resumed_search_asks_for_the_same_candidates_and_evaluates_only_the_new_ones(
    tmp_path: Path,
) -> None:
    space = Space((Dimension("x.a", 0.0, 1.0), Dimension("x.b", 0.0, 1.0)), {})
    evaluated: list[str] = []

    def submit(xs: list[list[float]], bounds: list[float], keep: Callable[[Record], None]) -> list[Record]:
        evaluated.extend(candidate_key(x) for x in xs)
        out = [Record(x, (x[0] - 0.3) ** 2 + (x[1] - 0.7) ** 2, {"figures": []}) for x in xs]
        for record in out:
            keep(record)
        return out

    def quiet(line: str) -> None:
        pass

    first = SearchSettings(seed=5, popsize=5, maxiter=50, budget=40)
    best_a = search(space, first, Journal(tmp_path), submit, progress=quiet)
    assert len(evaluated) == 40 and best_a is not None
    done = list(evaluated)
    more = SearchSettings(seed=5, popsize=5, maxiter=50, budget=80)
    best_b = search(space, more, Journal(tmp_path), submit, progress=quiet)
    assert evaluated[:40] == done and len(evaluated) == 80  # the first 40 came from the journal
    assert best_b is not None and best_b.loss <= best_a.loss
    lines = (tmp_path / "evaluations.jsonl").read_text().splitlines()
    assert len(lines) == 80 and json.loads(lines[0])["x"] == json.loads(done[0])


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["runs", "missing.db"], "missing.db: no such file"),
        (["paper", "--vary", "valves.no_such_thing"], "no documented range for valves.no_such_thing"),
        (["paper", "--range", "friction.static_n=0.1:5"], "within its physical range"),
        (["paper", "--layouts", "3/3"], "no arrangement 3/3"),
        (["resume", "nowhere"], "holds no fit"),
        (["paper", "--plant-impl", "fortran"], "plant implementation must be one of python, c"),
    ],
)
def test_bad_input_is_refused_with_exit_2_and_nothing_written(
    tmp_path: Path, args: list[str], message: str
) -> None:
    out = tmp_path / "fit"
    extra = [] if args[0] == "resume" else ["--out", str(out)]
    argv = bench_argv(
        "fit-plant", *[str(tmp_path / a) if a in ("missing.db", "nowhere") else a for a in args], *extra
    )
    done = subprocess.run(argv, env=ENV, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr
    assert not out.exists()


def test_stopping_a_losing_candidate_early_changes_nothing_in_the_search(tmp_path: Path) -> None:
    # a loss of two stages; stopped after the first when that already passes the member it competes with
    space = Space(tuple(Dimension(f"x.{k}", 0.0, 1.0) for k in "abc"), {})

    def stages(x: list[float]) -> tuple[float, float]:
        return abs(x[0] - 0.2) + (x[1] - 0.6) ** 2, 3.0 * (x[2] - 0.4) ** 2

    asked: dict[str, list[str]] = {"full": [], "staged": []}
    stopped = [0]

    def full(xs: list[list[float]], bounds: list[float], keep: Callable[[Record], None]) -> list[Record]:
        asked["full"] += [candidate_key(x) for x in xs]
        out = [Record(x, sum(stages(x))) for x in xs]
        for record in out:
            keep(record)
        return out

    def staged(xs: list[list[float]], bounds: list[float], keep: Callable[[Record], None]) -> list[Record]:
        asked["staged"] += [candidate_key(x) for x in xs]
        out = []
        for x, bound in zip(xs, bounds, strict=True):
            first, second = stages(x)
            if first > bound:
                stopped[0] += 1
                out.append(Record(x, first, {"partial": True}))
            else:
                out.append(Record(x, first + second))
            keep(out[-1])
        return out

    settings = SearchSettings(seed=7, popsize=6, maxiter=25)
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    best_full = search(space, settings, Journal(tmp_path / "a"), full, progress=lambda line: None)
    best_staged = search(space, settings, Journal(tmp_path / "b"), staged, progress=lambda line: None)
    assert asked["staged"] == asked["full"]  # the same candidates in the same order
    assert best_staged is not None and best_full is not None
    assert best_staged.x == best_full.x and best_staged.loss == best_full.loss
    assert stopped[0] > len(asked["full"]) // 4  # and the early stops did happen
