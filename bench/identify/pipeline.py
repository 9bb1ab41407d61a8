"""The identification procedure of Section 2: operating point, estimation/validation split, ARX grid,
selection, and the model file of the chosen structure."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime

import numpy as np

from bench.identify.arx import poles
from bench.identify.data import IdentData, remove_operating_point, split_estimation_validation
from bench.identify.errors import DataError
from bench.identify.model_file import ModelFile
from bench.identify.options import Criterion
from bench.identify.paper import PAPER_EQUATION, paper_model
from bench.identify.selection import StructureResult, evaluate_grid, picks, select
from bench.identify.structures import Structure
from protocol.meta import package_version


@dataclass(frozen=True)
class Identification:
    """Everything one identification produced (inputs to the report and the model file)."""

    data: IdentData
    """The record as loaded (with its operating point)."""
    estimation: IdentData
    validation: IdentData
    """Both without the operating point."""
    results: tuple[StructureResult, ...]
    chosen: StructureResult
    criterion: Criterion
    detrend: str
    estimation_fraction: float
    """The estimation share of one record; NaN when the validation data is a separate run."""
    u_offset: float
    """Input operating point removed before the fit (the chosen model's own input bias not included)."""
    y_offset: float
    validation_data: IdentData | None = None
    """The separate validation record as loaded (None: the validation part is the end of ``data``)."""

    @property
    def separate_validation(self) -> bool:
        """True when the validation data is a separate excitation, not a part of the estimation record."""
        return self.validation_data is not None

    @property
    def model_u_offset(self) -> float:
        """The chosen model's input operating point: y - y_offset = G (u - model_u_offset)."""
        return self.u_offset + self.chosen.u_offset

    def model_file(self, kind: str | None = None) -> ModelFile:
        """The chosen model with its criteria, every structure's criteria and the sources.

        ``kind`` ("position" or "force") adds the paper's model beside it: ``paper_equation`` (eq 6 or 7),
        ``paper_poles`` and ``paper_zeros``, in the same [[re, im], ...] form as ``poles``.
        """
        best = self.chosen
        zeros = np.roots(best.model.b) if best.model.nb > 1 else np.array([])
        paper = paper_reference(kind) if kind in PAPER_EQUATION else {}
        return ModelFile(
            na=best.structure.na,
            nb=best.structure.nb,
            nk=best.structure.nk,
            a=tuple(float(v) for v in best.model.a),
            b=tuple(float(v) for v in best.model.b),
            ts=self.data.ts_s,
            fit_pct=best.fit_pct,
            fpe=best.fpe,
            output=self.data.output_name,
            output_unit=self.data.output_unit,
            input=self.data.input_name,
            u_offset=self.model_u_offset,
            y_offset=self.y_offset,
            extra={
                "one_step_fit_pct": best.one_step_fit_pct,
                "loss_v": best.loss_v,
                "aic_paper": best.aic_paper,
                "aic_normalized": best.aic_normalized,
                "n_estimation": best.n_estimation,
                "poles": [[float(p.real), float(p.imag)] for p in best.poles],
                "zeros": [[float(z.real), float(z.imag)] for z in zeros],
                "stable": best.stable,
                **paper,
                "selected_by": self.criterion.value,
                "picks": {name: str(s) for name, s in picks(self.results).items()},
                "structures": [structure_row(r) for r in self.results],
                "detrend": self.detrend,
                "estimation_fraction": None if self.separate_validation else self.estimation_fraction,
                "validation": "separate run" if self.separate_validation else "end of the record",
                "stable_structures": sum(1 for r in self.results if r.stable),
                "n_samples": self.data.n_samples,
                "segments": len(self.data.segments),
                "sources": list(self.data.sources)
                + (list(self.validation_data.sources) if self.validation_data is not None else []),
                "created_utc": datetime.now(UTC).isoformat(timespec="seconds"),
                "package_version": package_version(),
            },
        )


def _pairs(values: np.ndarray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in np.asarray(values, dtype=complex)]


def paper_reference(kind: str) -> dict[str, object]:
    """The paper's model for ``kind`` as model.json keys: paper_equation, paper_poles, paper_zeros."""
    model = paper_model(kind)
    return {
        "paper_equation": PAPER_EQUATION[kind],
        "paper_poles": _pairs(poles(model)),
        "paper_zeros": _pairs(np.roots(model.b)),
    }


def structure_row(result: StructureResult) -> dict[str, object]:
    """One structure's criteria as a plain dict (for JSON and the report table)."""
    return {
        "structure": str(result.structure),
        "na": result.structure.na,
        "nb": result.structure.nb,
        "nk": result.structure.nk,
        "loss_v": result.loss_v,
        "fpe": result.fpe,
        "aic_paper": result.aic_paper,
        "aic_normalized": result.aic_normalized,
        "fit_pct": result.fit_pct,
        "one_step_fit_pct": result.one_step_fit_pct,
        "u_offset": result.u_offset,
        "stable": result.stable,
        "a": [float(v) for v in result.model.a],
        "b": [float(v) for v in result.model.b],
    }


def identify(
    data: IdentData,
    structures: Sequence[Structure],
    *,
    detrend: str,
    estimation_fraction: float,
    criterion: Criterion = Criterion.FPE,
    validation: IdentData | None = None,
) -> Identification:
    """Split, remove the estimation data's operating point from both parts, fit every structure, select
    by ``criterion`` among the stable structures (:func:`select`). The validation samples influence
    nothing but the fit: not the model, not its operating point (MATLAB: ``getTrend`` of the estimation
    data, ``detrend`` of both with it).

    With ``validation`` (a separate excitation, e.g. another seed's run recorded in the same command) all
    of ``data`` estimates and ``validation`` validates; ``estimation_fraction`` is then not used.
    """
    if validation is None:
        raw_estimation, raw_validation = split_estimation_validation(data, estimation_fraction)
    else:
        if validation.ts_s != data.ts_s:
            raise DataError(
                f"validation record Ts {validation.ts_s} s differs from the estimation record's {data.ts_s} s"
            )
        raw_estimation, raw_validation = data, validation
    estimation, u_offset, y_offset = remove_operating_point(raw_estimation, detrend)
    validation_data, _, _ = remove_operating_point(raw_validation, detrend, reference=raw_estimation)
    results = tuple(evaluate_grid(estimation, validation_data, structures, input_bias=detrend == "bias"))
    return Identification(
        data=data,
        estimation=estimation,
        validation=validation_data,
        results=results,
        chosen=select(results, criterion),
        criterion=criterion,
        detrend=detrend,
        estimation_fraction=estimation_fraction if validation is None else float("nan"),
        u_offset=u_offset,
        y_offset=y_offset,
        validation_data=validation,
    )


@dataclass(frozen=True)
class DetrendChoice:
    """The operating-point treatment chosen for a record, and the validation fit each one gave."""

    chosen: str
    fits: dict[str, float]
    """Detrend -> validation fit (eq 5, %) of the structure the criterion picked with it."""
    failures: dict[str, str]
    """Detrend -> why no model could be fitted with it."""
    unstable: frozenset[str] = frozenset()
    """The detrends whose selected model is not stable (never preferred to a stable one)."""

    def line(self) -> str:
        """One line saying what was chosen and why."""
        tried = ", ".join(
            f"{name} {fit:.2f} %" + (" (unstable)" if name in self.unstable else "")
            for name, fit in self.fits.items()
        )
        refused = "".join(f"; {name}: {why}" for name, why in self.failures.items())
        return f"detrend {self.chosen} chosen by the validation fit (tried: {tried}{refused})"


def identify_choosing_detrend(
    data: IdentData,
    structures: Sequence[Structure],
    detrends: Sequence[str],
    *,
    estimation_fraction: float,
    criterion: Criterion = Criterion.FPE,
    validation: IdentData | None = None,
    margin_pct: float = 1.0,
) -> tuple[Identification, DetrendChoice]:
    """:func:`identify` with each of ``detrends`` (in order of preference); the first one is kept unless
    another one's selected model simulates the validation data better (eq 5) by more than ``margin_pct``
    percentage points, a stable model before an unstable one. The record's statistics cannot tell whether
    its operating point is a mean (a PRBS around it), a rest state (a record from rest) or an input bias
    (the position model's asymmetry), but the validation data can. A detrend with which nothing can be
    fitted is skipped; DataError if none can."""
    results: dict[str, Identification] = {}
    failures: dict[str, str] = {}
    for detrend in detrends:
        try:
            results[detrend] = identify(
                data,
                structures,
                detrend=detrend,
                estimation_fraction=estimation_fraction,
                criterion=criterion,
                validation=validation,
            )
        except DataError as exc:
            failures[detrend] = str(exc)
    if not results:
        raise DataError("no operating-point treatment gives a model: " + "; ".join(failures.values()))
    fits = {name: float(result.chosen.fit_pct) for name, result in results.items()}

    def score(name: str) -> tuple[bool, float]:
        return results[name].chosen.stable, float(np.nan_to_num(fits[name], nan=-np.inf))

    best = next(iter(results))
    for name in results:
        stable, fit = score(name)
        best_stable, best_fit = score(best)
        if (stable and not best_stable) or (stable == best_stable and fit > best_fit + margin_pct):
            best = name
    unstable = frozenset(name for name, result in results.items() if not result.chosen.stable)
    return results[best], DetrendChoice(best, fits, failures, unstable)
