#!/usr/bin/env python3
"""Check (or rewrite) every measured figure the docs quote against the command that produces it.

The figures live in ``docs/figures.toml``: each ``[[figure]]`` names a doc, a piece of its text with the
figures as placeholders (``"validation fit {fit:.1f} %"``, Python format specs), the source that measures
them and, per placeholder, an expression over the source's output and a tolerance. A source
(``[sources.NAME]``) is a command as a user runs it (``pneumo-bench ...``, in a fresh folder, ``{out}``
its output folder) and the JSON it prints or the files it writes (``read``); a few sources are computations
of the library's own (``python = "NAME"``, the functions at the end of this file). Each source runs once.

    python3 scripts/doc_figures.py                 # rerun the suite's sources, check their figures
    python3 scripts/doc_figures.py --all           # every source, the benchmarks too (minutes)
    python3 scripts/doc_figures.py --update        # rewrite the docs' figures with what was measured
    python3 scripts/doc_figures.py --only identify-position --update
    python3 scripts/doc_figures.py --list          # the registry: sources, figures, where
    python3 scripts/doc_figures.py --inventory     # numbers in measured blocks no figure accounts for

After a change of the default plant: ``--all --update``, read the diff of ``docs/``, commit it with the
change. A figure outside its tolerance makes ``--check`` exit 1 naming doc, text, quoted and measured
value; ``tests/cli/test_doc_figures.py`` runs the suite's sources (``suite = true``: seconds each) the same
way, so the docs follow the code. Benchmarks (wall-clock figures, ``suite = false``) are checked only here.

A doc marks the stretches whose numbers are measurements with ``<!-- measured -->`` ... ``<!-- /measured
-->``: every number there must belong to a registered figure or be an exempt reference (an equation,
table or section number, a seed, a structure named in code), or ``--inventory`` (and the test) list it.
Last line with ``--json``: one JSON object (figures checked, missed, per source timing).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
REGISTRY = ROOT / "docs" / "figures.toml"
MEASURED_OPEN = "<!-- measured -->"
MEASURED_CLOSE = "<!-- /measured -->"
NUMBER = r"[-+]?\d+(?:\.\d+)?"
GROUPED = r"[-+]?\d{1,3}(?:,\d{3})*(?:\.\d+)?"
"""A number written with thousands separators (a ``{name:,.0f}`` placeholder: 71,680)."""
COMMAND_TIMEOUT_S = 1800.0

EXEMPT = re.compile(
    r"eq\s*\(\d+\)|eqs?\s+\(?\d+\)?(?:\s*(?:[-,/]|and)\s*\(?\d+\)?)*|\(\d+\)|Table\s+\d+|Figure\s+\d+"
    r"|[Ss]ection\s+\d+(?:\.\d+)*|seed\s+\d+|0x[0-9A-Fa-f]+|\d+-\d+-\d+(?:\.\.\d+-\d+-\d+)?|`[^`]*`"
    r"|\+-\s*\d+|the paper's \d+(?:\.\d+)?\s*%"
)
"""What a number in a measured block may be without being a figure: an equation, table, figure or section
number, a seed, an address, an ARX structure, anything in code, a limit written +-N, a figure quoted from
the paper as the paper's."""


@dataclass
class Source:
    name: str
    run: str | None = None
    python: str | None = None
    read: dict[str, str] = field(default_factory=dict)
    suite: bool = False
    needs: list[str] = field(default_factory=list)
    """Sources whose output this one uses (run before it)."""
    about: str = ""


@dataclass
class Figure:
    doc: str
    text: str
    source: str
    values: dict[str, str]
    tolerance: dict[str, float | str]
    about: str = ""

    def pattern(self) -> tuple[re.Pattern[str], list[tuple[str, str]]]:
        """The regex of ``text`` (placeholders as groups) and the placeholders (name, format spec)."""
        parts = re.split(r"\{(\w+)(?::([^}]*))?\}", self.text)
        regex, fields = "", []
        for i, part in enumerate(parts):
            if i % 3 == 0:  # any run of white space matches any other: a reflowed paragraph still matches
                regex += r"\s+".join(re.escape(word) for word in re.split(r"\s+", part))
            elif i % 3 == 1:
                spec = parts[i + 1] or ""
                fields.append((part, spec))
                regex += r"(\S+?)" if spec.endswith("s") else f"({GROUPED})" if "," in spec else f"({NUMBER})"
        return re.compile(regex), fields


@dataclass
class Outcome:
    figure: Figure
    quoted: dict[str, str]
    measured: dict[str, Any]
    misses: list[str]


def load_registry(path: Path = REGISTRY) -> tuple[dict[str, Source], list[Figure]]:
    """The sources and figures of the registry, checked for what this script needs."""
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    sources = {}
    for name, body in data.get("sources", {}).items():
        source = Source(name=name, **body)
        if (source.run is None) == (source.python is None):
            raise ValueError(f"{path}: source {name!r} needs exactly one of run, python")
        sources[name] = source
    figures = []
    for index, body in enumerate(data.get("figure", [])):
        body = dict(body)
        tolerance = body.pop("tolerance", {})
        base = {k: body.pop(k) for k in ("doc", "text", "source") if k in body}
        about = body.pop("about", "")
        if set(base) != {"doc", "text", "source"} or base["source"] not in sources:
            raise ValueError(f"{path}: figure {index + 1} needs doc, text and a known source ({base})")
        figure = Figure(**base, values={k: str(v) for k, v in body.items()}, tolerance=tolerance, about=about)
        names = {name for name, _ in figure.pattern()[1]}
        if names != set(figure.values):
            raise ValueError(f"{path}: figure {figure.text!r}: placeholders {sorted(names)} need values")
        figures.append(figure)
    return sources, figures


# --- running sources ----------------------------------------------------------------------------------
def bench_env() -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONHOME"}
    env["PYTHONPATH"] = os.pathsep.join(p for p in (str(ROOT), env.get("PYTHONPATH", "")) if p)
    env.setdefault("MPLBACKEND", "Agg")
    return env


def program_argv(command: str) -> list[str]:
    """``pneumo-bench ...`` / ``pneumo-emulator ...`` / ``python3 ...`` on this checkout's code."""
    words = shlex.split(command)
    programs = {
        "pneumo-bench": [sys.executable, "-m", "bench"],
        "pneumo-emulator": [sys.executable, "-m", "emulator"],
    }
    if words[0] in programs:
        return [*programs[words[0]], *words[1:]]
    if words[0] in ("python3", "python"):
        return [sys.executable, *words[1:]]
    return words


def run_source(source: Source, work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The namespace a source's figures are computed in: ``stdout`` (its last JSON line), ``text``
    (stdout), each ``read`` file (JSON, or text). A Python source gets the folder and what the sources
    before it gave (``done``: by name)."""
    if source.python is not None:
        return {"stdout": PYTHON_SOURCES[source.python](work, done)}
    out = work / source.name
    command = source.run.format(out=out, root=ROOT, work=work)  # type: ignore[union-attr]
    started = time.monotonic()
    done = subprocess.run(
        program_argv(command),
        cwd=work,
        env=bench_env(),
        capture_output=True,
        text=True,
        timeout=COMMAND_TIMEOUT_S,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"{command!r} exited {done.returncode}: {done.stderr[-2000:]}")
    namespace: dict[str, Any] = {
        "text": done.stdout,
        "stderr": done.stderr,
        "stdout": None,
        "wall_s": time.monotonic() - started,  # a figure of the machine: only for suite = false sources
    }
    for line in reversed(done.stdout.splitlines()):
        try:
            namespace["stdout"] = json.loads(line)
            break
        except ValueError:
            continue
    for key, template in source.read.items():
        path = Path(template.format(out=out, root=ROOT, work=work))
        content = path.read_text(encoding="utf-8")
        try:
            namespace[key] = json.loads(content)
        except ValueError:
            namespace[key] = content
    return namespace


def with_needs(wanted: list[Source], sources: Mapping[str, Source]) -> list[Source]:
    """``wanted`` with the sources they need, each before the ones that need it, in registry order."""
    names: list[str] = []

    def add(name: str) -> None:
        for need in sources[name].needs:
            add(need)
        if name not in names:
            names.append(name)

    for source in wanted:
        add(source.name)
    return [sources[name] for name in names]


def evaluate(expression: str, namespace: Mapping[str, Any]) -> Any:
    """A value expression of the registry, over a source's namespace and the helpers below."""
    scope = {**HELPERS, **namespace}
    return eval(expression, {"__builtins__": SAFE_BUILTINS}, scope)


# --- checking ------------------------------------------------------------------------------------------
def within(quoted: float, measured: float, tolerance: float | str) -> bool:
    if isinstance(tolerance, str) and tolerance.endswith("%"):
        return abs(quoted - measured) <= abs(measured) * float(tolerance[:-1]) / 100.0
    return abs(quoted - measured) <= float(tolerance)


def check_figure(figure: Figure, text: str, namespace: Mapping[str, Any]) -> Outcome:
    pattern, fields = figure.pattern()
    found = pattern.findall(text)
    measured: dict[str, Any] = {}
    misses: list[str] = []
    if len(found) != 1:
        where = "not found" if not found else f"found {len(found)} times (make the text unique)"
        return Outcome(figure, {}, {}, [f"{figure.text!r} {where} in {figure.doc}"])
    groups = found[0] if isinstance(found[0], tuple) else (found[0],)
    quoted = {name: value for (name, _), value in zip(fields, groups, strict=True)}
    for name, spec in fields:
        try:
            value = evaluate(figure.values[name], namespace)
        except Exception as exc:
            misses.append(f"{name}: cannot compute {figure.values[name]!r}: {type(exc).__name__}: {exc}")
            continue
        measured[name] = value
        if spec.endswith("s") or isinstance(value, str):
            if str(value) != quoted[name]:
                misses.append(f"{name}: quoted {quoted[name]}, measured {value}")
            continue
        tolerance = figure.tolerance.get(name, _resolution(spec))
        if not isinstance(value, int | float) or not math.isfinite(value):
            misses.append(f"{name}: measured {value!r} is not a number")
        elif not within(float(quoted[name].replace(",", "")), float(value), tolerance):
            shown = format(value, spec) if spec else value
            misses.append(f"{name}: quoted {quoted[name]}, measured {shown} (tolerance {tolerance})")
    return Outcome(figure, quoted, measured, misses)


def _resolution(spec: str) -> float:
    """The default tolerance: half a unit of the last digit the format shows."""
    match = re.search(r"\.(\d+)f", spec)
    return 0.5 * 10 ** -(int(match.group(1)) if match else 0)


def _formatted(value: Any, spec: str, quoted: str) -> str:
    """``value`` as the doc shows it; a value the spec cannot show (a source that measured an error text
    where a number belongs) leaves the quoted text as it is: the check reports it as a miss."""
    try:
        return format(value, spec)
    except (TypeError, ValueError):
        return quoted


def update_figure(figure: Figure, text: str, measured: Mapping[str, Any]) -> str:
    pattern, fields = figure.pattern()

    def replace(match: re.Match[str]) -> str:
        out, last = [], match.start()
        for index, (name, spec) in enumerate(fields, start=1):
            out.append(text[last : match.start(index)])
            value = measured.get(name)
            out.append(match.group(index) if value is None else _formatted(value, spec, match.group(index)))
            last = match.end(index)
        out.append(text[last : match.end()])
        return "".join(out)

    return pattern.sub(replace, text, count=1)


def inventory(figures: list[Figure], docs: list[Path]) -> list[tuple[str, int, str]]:
    """Numbers inside measured blocks that no registered figure and no exempt pattern accounts for."""
    found = []
    for doc in docs:
        text = doc.read_text(encoding="utf-8")
        covered = []
        for figure in figures:
            if (ROOT / figure.doc) == doc:
                pattern, _ = figure.pattern()
                covered += [(m.start(), m.end()) for m in pattern.finditer(text)]
        for block in re.finditer(re.escape(MEASURED_OPEN) + r"(.*?)" + re.escape(MEASURED_CLOSE), text, re.S):
            start = block.start(1)
            body = block.group(1)
            spans = [(start + m.start(), start + m.end()) for m in EXEMPT.finditer(body)]
            for number in re.finditer(r"(?<![\w.])\d+(?:\.\d+)?", body):
                at = start + number.start()
                if any(lo <= at < hi for lo, hi in covered + spans):
                    continue
                line = text.count("\n", 0, at) + 1
                found.append((str(doc.relative_to(ROOT)), line, number.group(0)))
    return found


def measured_docs() -> list[Path]:
    return [p for p in sorted((ROOT / "docs").glob("*.md")) if MEASURED_OPEN in p.read_text(encoding="utf-8")]


# --- the command line -----------------------------------------------------------------------------------
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--all", action="store_true", help="every source, benchmarks included")
    parser.add_argument("--only", nargs="+", metavar="SOURCE", help="just these sources")
    parser.add_argument(
        "--update", action="store_true", help="rewrite the docs' figures with the measurement"
    )
    parser.add_argument("--list", action="store_true", help="print the registry and exit")
    parser.add_argument(
        "--inventory", action="store_true", help="numbers of measured blocks not accounted for"
    )
    parser.add_argument("--json", action="store_true", help="end with one JSON summary line")
    args = parser.parse_args(argv)
    sources, figures = load_registry()
    if args.list:
        for figure in figures:
            print(f"{figure.doc}: {figure.text!r}  <- {figure.source}")
        return 0
    if args.inventory:
        loose = inventory(figures, measured_docs())
        for doc, line, number in loose:
            print(f"{doc}:{line}: {number}")
        if args.json:
            print(json.dumps({"unaccounted": len(loose)}))
        return 1 if loose else 0
    wanted = [s for s in sources.values() if (args.all or s.suite)]
    if args.only:
        unknown = sorted(set(args.only) - set(sources))
        if unknown:
            parser.error(f"unknown source(s) {', '.join(unknown)}; known: {', '.join(sources)}")
        wanted = [sources[name] for name in args.only]
    wanted = with_needs(wanted, sources)
    outcomes: list[Outcome] = []
    timings: dict[str, float] = {}
    done: dict[str, dict[str, Any]] = {}
    texts = {doc: (ROOT / doc).read_text(encoding="utf-8") for doc in {f.doc for f in figures}}
    work = Path(tempfile.mkdtemp(prefix="doc-figures-"))
    try:
        for source in wanted:
            started = time.monotonic()
            try:
                namespace = run_source(source, work, done)
                done[source.name] = namespace
            except Exception as exc:
                namespace = None
                failure = f"source {source.name} failed: {exc}"
            timings[source.name] = round(time.monotonic() - started, 1)
            for figure in (f for f in figures if f.source == source.name):
                if namespace is None:
                    outcomes.append(Outcome(figure, {}, {}, [failure]))
                    continue
                outcome = check_figure(figure, texts[figure.doc], namespace)
                outcomes.append(outcome)
                if args.update and outcome.measured:
                    texts[figure.doc] = update_figure(figure, texts[figure.doc], outcome.measured)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    missed = [o for o in outcomes if o.misses]
    for outcome in outcomes:
        state = "MISS" if outcome.misses else "ok"
        print(f"{state:4} {outcome.figure.doc}: {outcome.figure.text!r}")
        for miss in outcome.misses:
            print(f"       {miss}")
    if args.update:
        for doc, text in texts.items():
            path = ROOT / doc
            if path.read_text(encoding="utf-8") != text:
                path.write_text(text, encoding="utf-8")
                print(f"updated {doc}")
    if args.json:
        summary = {
            "figures": len(outcomes),
            "missed": len(missed),
            "misses": [{"doc": o.figure.doc, "text": o.figure.text, "why": o.misses} for o in missed],
            "sources_s": timings,
        }
        print(json.dumps(summary))
    return 1 if missed and not args.update else 0


# --- helpers for the registry's expressions ----------------------------------------------------------------
def velocity_gain(model: Mapping[str, Any]) -> float:
    """B(1)/A'(1) of a model.json (its pole nearest z = 1 divided out), as ``identify``'s report gives it."""
    sys.path.insert(0, str(ROOT))
    import numpy as np

    from bench.identify.arx import ArxModel
    from bench.identify.arx import velocity_gain as gain

    arx = ArxModel(a=np.array(model["a"]), b=np.array(model["b"]), nk=int(model["nk"]), loss=0.0, n_samples=0)
    return float(gain(arx))


def dc_gain(model: Mapping[str, Any]) -> float:
    """B(1)/A(1) of a model.json (N per count for a force model)."""
    return float(sum(model["b"]) / (1.0 + sum(model["a"])))


def paper_dc_gain(kind: str = "force") -> float:
    """The DC gain of the paper's eq (7)."""
    sys.path.insert(0, str(ROOT))
    from bench.identify.arx import dc_gain as gain
    from bench.identify.paper import paper_model

    return float(gain(paper_model(kind)))


def structure(model: Mapping[str, Any], name: str) -> Mapping[str, Any]:
    """The entry of ``name`` (``"3-3-1"``) in a model.json's structure table."""
    for entry in model["structures"]:
        if entry["structure"] == name:
            return entry
    raise KeyError(f"no structure {name} in the model file")


def paper_velocity_gain(kind: str = "position") -> float:
    """The velocity gain of the paper's eq (6), as the report beside an identified model gives it."""
    sys.path.insert(0, str(ROOT))
    from bench.identify.arx import velocity_gain as gain
    from bench.identify.paper import paper_model

    return float(gain(paper_model(kind)))


def speed_at(curve: list[list[float]], duty: int) -> list[float]:
    """The [extending, retracting] speeds at ``duty`` of a speed curve given as [[duty, ext, ret], ...]."""
    for point in curve:
        if int(point[0]) == duty:
            return [float(v) for v in point[1:]]
    raise KeyError(f"no duty {duty} in the speed curve")


def fidelity(summary: Mapping[str, Any], key: str) -> Mapping[str, Any]:
    """The scorecard entry ``key`` (``"table3.0.5"``) of a campaign's summary.json."""
    for entry in summary["fidelity"]:
        if entry["key"] == key:
            return entry
    raise KeyError(f"no scorecard figure {key} in the summary")


def number_in(text: str, pattern: str) -> float:
    """The number ``pattern``'s first group finds in ``text`` (a figure a report states in words)."""
    match = re.search(pattern, text)
    if match is None:
        raise KeyError(f"{pattern!r} not in {text!r}")
    return float(match.group(1))


def default_preset() -> str:
    """The name of the preset the default plant is (``emulator.plant.presets.DEFAULT``)."""
    sys.path.insert(0, str(ROOT))
    from emulator.plant import presets

    return str(presets.DEFAULT)


def speed_point(record: Mapping[str, Any], duty: int) -> Mapping[str, Any]:
    """The speed point at ``duty`` of a calibration record (``calibrate --json``)."""
    for point in record["speed"]["points"]:
        if int(point["duty_pwm"]) == int(duty):
            return point
    raise KeyError(f"no speed point at duty {duty} in the record")


def missed_duties(record: Mapping[str, Any]) -> list[int]:
    """The duties of a calibration record (``calibrate --json``) with a stroke that missed its window."""
    points = record["speed"]["points"]
    missed = [p for p in points if p.get("extend_mm_s") is None or p.get("retract_mm_s") is None]
    return [int(p["duty_pwm"]) for p in missed]


def real_parts(pairs: list[list[float]]) -> list[float]:
    """Real parts of poles given as [[re, im], ...], descending."""
    return sorted((p[0] for p in pairs), reverse=True)


def ivp(record: Mapping[str, Any], method: str, calls: str) -> Mapping[str, Any]:
    """bench_plant's ladder result for one solve_ivp configuration (``calls``: single or per_sample)."""
    return next(c for c in record["solve_ivp"] if c["method"] == method and c["calls"] == calls)


HELPERS: dict[str, Callable[..., Any]] = {
    "velocity_gain": velocity_gain,
    "paper_velocity_gain": paper_velocity_gain,
    "dc_gain": dc_gain,
    "paper_dc_gain": paper_dc_gain,
    "structure": structure,
    "real_parts": real_parts,
    "speed_at": speed_at,
    "fidelity": fidelity,
    "number_in": number_in,
    "default_preset": default_preset,
    "missed_duties": missed_duties,
    "speed_point": speed_point,
    "ivp": ivp,
}
SAFE_BUILTINS = {
    **{"abs": abs, "min": min, "max": max, "sum": sum, "len": len, "round": round, "sorted": sorted},
    **{"float": float, "int": int, "format": format, "log": math.log},
}


def run_bench(work: Path, *args: str) -> subprocess.CompletedProcess[str]:
    """``pneumo-bench ARGS`` on this checkout, in ``work``."""
    return subprocess.run(
        [sys.executable, "-m", "bench", *args],
        cwd=work,
        env=bench_env(),
        capture_output=True,
        text=True,
        timeout=COMMAND_TIMEOUT_S,
        check=False,
    )


def csv_identification(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """``identify --from-csv`` on the bench's export of the estimation run of ``identify --model position``
    (the source ``identify-position``): by default and with ``--all-rows`` (exit 2 when refused)."""
    model = done["identify-position"]["model"]
    db, run = model["sources"][0].split("#run")[0], int(model["sources"][0].split("#run")[1].split("/")[0])
    exported = run_bench(work, "export", db, "--csv", "--out", str(work / "csv-export"))
    if exported.returncode != 0:
        raise RuntimeError(f"export failed: {exported.stderr[-1000:]}")
    csv = work / "csv-export" / f"{Path(db).stem}-run{run}.csv"
    out: dict[str, Any] = {}
    for name, extra in (("default", ()), ("all_rows", ("--all-rows",))):
        fitted = run_bench(
            work, "identify", "--from-csv", str(csv), "--input", "pwm", "--output", "position_mm",
            "--ts", "0.01", "--out", str(work / f"csv-{name}"), "--json", *extra,
        )  # fmt: skip
        out[f"{name}_exit"] = fitted.returncode
        out[name] = json.loads(fitted.stdout.splitlines()[-1]) if fitted.returncode == 0 else None
    return out


def paper_designs(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The paper's designs (Section 7.1 parameters) on its own models, eq (6) and (7) as the register
    defaults hold them, closed loop on those linear models: the PFC poles of eq (23) (paper law) and the
    rise (10-90 %) and settling (2 %) times of python-control's ``step_info`` on the simulated step (PWM
    limited to +-255), with the offset-free law the firmware runs."""
    sys.path.insert(0, str(ROOT))
    import control

    from bench.design.design import design_pfc_o
    from bench.design.response import step_response
    from bench.design.statespace import companion_form
    from bench.identify.paper import paper_model
    from protocol.constants import ControlLaw

    out: dict[str, Any] = {}
    cases = (  # label, model, psi, observer poles, design step, the steps simulated, unit
        ("position", "position", 0.95, (0.05, 0.04, 0.001), 10.0, (10.0, 80.0, 90.0, 100.0), "mm"),
        ("force", "force", 0.92, (0.05, 0.23, 0.01), 20.0, (20.0, 30.0, 60.0, 90.0, 120.0), "N"),
        ("force_psi2", "force", 0.92**2, (0.05, 0.23, 0.01), 20.0, (20.0,), "N"),  # psi per coincidence step
    )
    for label, kind, psi, poles, design_step, steps, unit in cases:
        arx = paper_model(kind)
        model = companion_form(tuple(arx.a), tuple(arx.b))
        for law in ControlLaw:
            design = design_pfc_o(
                model,
                ts_s=0.01,
                psi=psi,
                n=2,
                observer_poles=poles,
                law=law,
                reference_step=design_step,
                pwm_limit=255.0,
                max_first_move_factor=4.0,
                unit=unit,
            )
            if law is ControlLaw.PAPER:
                pfc = design.verdict.pfc
                out[f"{label}_pfc_poles"] = sorted((complex(p).real for p in pfc), reverse=True)
                continue
            for step in steps:
                response = step_response(
                    model, design.gains, design.k_ob_array(), law, step=step, n_samples=300, ts_s=0.01,
                    pwm_limit=255.0,
                )  # fmt: skip
                info = control.step_info(response.y, T=response.time_s, yfinal=step)
                out[f"{label}_{step:g}"] = {"rise_s": info["RiseTime"], "settling_s": info["SettlingTime"]}
    out["force_reference"] = reference_force_steps()
    return out


def reference_force_steps() -> dict[str, dict[str, float]]:
    """Table 2's loading steps (0 N to 30, 60, 90 and 120 N) in the report's python-control reference
    (``bench/report/reference.py``: the default force bank of the register table, eq 40's quantisation,
    whole PWM counts, the offset-free law), read with the report's metrics over the 17 s after the step."""
    from bench.design.registers import decode_bank
    from bench.report.metrics import step_metrics
    from bench.report.reference import quantize_force_n, simulate_step
    from protocol.constants import FORCE_ADC_SLOPE_N, TICK_PERIOD_S, ControlLaw, DeviceKind
    from protocol.registers import REGISTER_TABLES

    bank = decode_bank({r.name: r.default for r in REGISTER_TABLES[DeviceKind.ACTUATOR]}, "force")
    out = {}
    for step_n in (30.0, 60.0, 90.0, 120.0):
        response = simulate_step(
            bank, ControlLaw.OFFSET_FREE, ts_s=TICK_PERIOD_S, initial=0.0, reference=step_n, duration_s=17.0,
            pwm_limit=255.0, quantize=quantize_force_n,
        )  # fmt: skip
        metrics = step_metrics(
            response.time_s, response.output, t_step_s=0.0, initial=0.0, reference=step_n,
            settling_floor=FORCE_ADC_SLOPE_N,
        )  # fmt: skip
        out[f"{step_n:g}"] = {"rise_s": float(metrics.rise_s), "settling_s": float(metrics.settling_s)}
    return out


def paper_models(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """What eq (6) and (7) as printed say (the registers' default models, ``bench.identify.paper``): the
    poles, eq (6)'s velocity gain B(1)/A'(1) (per sample per count and in mm/s at PWM 255), eq (7)'s DC gain,
    and the time constants -Ts / ln(p) of the poles the docs name."""
    sys.path.insert(0, str(ROOT))
    from bench.identify import dc_gain, poles, velocity_gain
    from bench.identify.paper import paper_model
    from bench.report.paper_data import TABLE2_FORCE
    from protocol.constants import FORCE_ADC_SLOPE_N, PWM_MAX, TICK_PERIOD_S

    position, force = paper_model("position"), paper_model("force")
    position_poles = sorted((complex(p).real for p in poles(position)), reverse=True)
    force_pole = max(complex(p).real for p in poles(force))
    gain = float(velocity_gain(position))
    return {
        "position_poles": position_poles,
        "velocity_gain_mm_per_sample_per_count": gain,
        "velocity_gain_mm_s_at_255": gain * PWM_MAX / TICK_PERIOD_S,
        "velocity_gain_mm_s_per_count": gain / TICK_PERIOD_S,
        "velocity_lag_ms": -1000.0 * TICK_PERIOD_S / math.log(position_poles[1]),
        "force_dc_gain_n_per_count": float(dc_gain(force)),
        "force_slow_pole": force_pole,
        "force_slow_pole_ms": -1000.0 * TICK_PERIOD_S / math.log(force_pole),
        "adc_count_pct_of_90_n": 100.0 * FORCE_ADC_SLOPE_N / 90.0,  # one count of eq (40) on a 90 N step
        "table2_simulated_ess_pct": TABLE2_FORCE["simulation"]["ess_pct"],
    }


def paper_data(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The paper's published figures as the code holds them (``bench/report/paper_data.py``)."""
    sys.path.insert(0, str(ROOT))
    from bench.report.paper_data import paper_summary

    return paper_summary()


def plant_defaults(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """What the default plant's parameters say without running it: each valve's opening threshold
    255 t_d,on / T_pwm (the duty below which it never opens), its opening delay and the carrier period, the
    piston areas and the push (Ps - Pa) Ar of a pressure-centre valve at rest."""
    sys.path.insert(0, str(ROOT))
    from emulator.plant.physical_params import PhysicalParams

    params = PhysicalParams()
    valves = params.valves
    return {
        "area_1_cm2": 1e4 * params.area_1_m2,
        "area_2_cm2": 1e4 * params.area_2_m2,
        "pressure_centre_push_n": (params.air.supply_pa - params.air.atmosphere_pa) * params.rod_area_m2,
        "threshold_pwm": [valves.opening_threshold_pwm(1), valves.opening_threshold_pwm(2)],
        "opening_delay_ms": [1000.0 * valves.opening_delay_1_s, 1000.0 * valves.opening_delay_2_s],
        "pwm_period_ms": 1000.0 * valves.pwm_period_s,
    }


def calibrate_noisy(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """``pneumo-bench calibrate --plant-params`` on the plant docs/calibration.md describes: the default
    plant with a 2.4 ms opening delay and noisy sensors; its record, with the plant's opening threshold."""
    sys.path.insert(0, str(ROOT))
    from emulator.plant import load_params

    plant = work / "noisy.toml"
    plant.write_text(
        'kind = "nonlinear"\n[valves]\nopening_delay_s = 0.0024\n'
        "[sensors]\nposition_noise_counts = 1\nforce_noise_n = 0.3\n",
        encoding="utf-8",
    )
    out = work / "noisy-calibration.toml"
    calibrated = run_bench(work, "calibrate", "--plant-params", str(plant), "--out", str(out), "--json")
    if calibrated.returncode != 0:
        raise RuntimeError(f"calibrate failed: {calibrated.stderr[-1000:]}")
    record = json.loads(calibrated.stdout.splitlines()[-1])
    valves = load_params(plant).valves  # type: ignore[union-attr]
    record["threshold_pwm"] = max(valves.opening_threshold_pwm(1), valves.opening_threshold_pwm(2))
    return record


def firmware_images(work: Path, done: Mapping[str, dict[str, Any]]) -> dict[str, Any]:
    """The target images' sizes and cycles (docs/firmware.md, "Target builds and budgets"): each built
    through its target's Makefile with ``emulator.cfirmware.targets.build_image`` (cached by its inputs):
    flash, static RAM, the worst stack bound, the actuator's flash by source file; the most boards an
    ATmega328P bridge keeps within 32 KB / 2 KB; the measurement images in simavr (worst cycles per
    section, stack touched). All as ``benchmarks/bench_firmware.py`` measures them, whose accounting
    this borrows; deterministic for a toolchain, so checked exactly."""
    sys.path.insert(0, str(ROOT))
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from bench_firmware import flash_by_source

    from emulator.cfirmware import targets
    from emulator.cfirmware.simavr import F_CPU_HZ
    from protocol import register_map
    from protocol.c_tables import REG_TYPE_BITS, _sorted, storage_layout
    from protocol.constants import TICK_PERIOD_S, DeviceKind

    def sizes(image: Any) -> dict[str, int]:
        return {"flash": image.flash_bytes, "sram": image.static_ram_bytes, "stack": image.stack.bytes,
                "ram": image.ram_bytes}  # fmt: skip

    out: dict[str, Any] = {
        "avr_actuator": sizes(targets.build_image("avr", targets.ACTUATOR)),
        "avr_bridge_4": sizes(targets.build_image("avr", targets.BRIDGE, bridge_boards=4)),
        "m0_actuator": sizes(targets.build_image("m0", targets.ACTUATOR)),
        "m0_bridge": sizes(targets.build_image("m0", targets.BRIDGE)),
        "avr_flash_budget": targets.AVR_BUDGET_FLASH,
        "avr_ram_budget": targets.AVR_BUDGET_RAM,
        "avr_flash_by_source": flash_by_source(targets.build_image("avr", targets.ACTUATOR)),
        "avr_flash_limit": targets.AVR_FLASH_LIMIT,
        "avr_ram_limit": targets.AVR_RAM_LIMIT,
        "bridge_boards": 4,  # the condition of avr_bridge_4: the Makefile's default BRIDGE_BOARDS
        "f_cpu_hz": F_CPU_HZ,
        "period_cycles": round(TICK_PERIOD_S * F_CPU_HZ),
    }
    table = _sorted(DeviceKind.ACTUATOR)
    banks = [(base, base + register_map.GAIN_BANK_SIZE) for base in register_map.GAIN_BANKS.values()]
    out["actuator_storage_bytes"] = storage_layout(table)[1]
    out["actuator_bank_bytes"] = sum(
        REG_TYPE_BITS[r.type] // 8 for r in table if any(lo <= r.address < hi for lo, hi in banks)
    )
    tick = targets.run_simavr(targets.build_image("avr", targets.TICK_PROGRAM))
    codec = targets.run_simavr(targets.build_image("avr"))
    out["avr_cycles"] = {"frame": tick.worst[0], "tick": tick.worst[1], "codec": codec.sections[0]}
    out["avr_stack_measured"] = tick.stack_bytes
    for boards in range(4, 17):
        image = targets.build_image("avr", targets.BRIDGE, bridge_boards=boards)
        if image.flash_bytes > targets.AVR_FLASH_LIMIT or image.ram_bytes > targets.AVR_RAM_LIMIT:
            break
        out["avr_bridge_boards_reached"], out["avr_bridge_max"] = boards, sizes(image)
    return out


PYTHON_SOURCES: dict[str, Callable[[Path, Mapping[str, dict[str, Any]]], dict[str, Any]]] = {
    "paper_designs": paper_designs,
    "paper_models": paper_models,
    "paper_data": paper_data,
    "plant_defaults": plant_defaults,
    "calibrate_noisy": calibrate_noisy,
    "csv_identification": csv_identification,
    "firmware_images": firmware_images,
}


if __name__ == "__main__":
    sys.exit(main())
