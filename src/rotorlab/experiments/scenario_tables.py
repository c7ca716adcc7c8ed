"""The tables of a scenario's studies: ``[batch]`` (perturbed copies), ``[[cases]]`` and
``[[variants]]`` (comparisons), ``[campaign]`` (dispersed runs with statistics),
``[tuning]`` (Optuna studies) and ``[report]``. :mod:`rotorlab.experiments.scenario` holds
the scenario that contains them (and re-exports them)."""

from __future__ import annotations

from typing import Annotated, Any, Literal, Self

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

from rotorlab.experiments import builtin_blocks  # noqa: F401  (registers the built-in blocks)
from rotorlab.experiments.dispersion import DispersionSpec
from rotorlab.experiments.metrics import METRICS
from rotorlab.vehicles.model import (
    StrictModel,
)

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]
NonNegVec3 = tuple[NonNeg, NonNeg, NonNeg]


class Perturbation(StrictModel):
    """``[batch.perturb]``: standard deviations of Gaussian perturbations per run."""

    p_W_m: NonNegVec3 = (0.0, 0.0, 0.0)
    """Std of the initial position per axis [m]."""
    v_W_m_s: NonNegVec3 = (0.0, 0.0, 0.0)
    """Std of the initial velocity per axis [m/s]."""
    rpy_deg: NonNegVec3 = (0.0, 0.0, 0.0)
    """Std of the initial roll, pitch, yaw [deg]."""
    w_B_deg_s: NonNegVec3 = (0.0, 0.0, 0.0)
    """Std of the initial body rates [deg/s]."""
    mass_rel: Annotated[float, Field(ge=0, le=0.3, allow_inf_nan=False)] = 0.0
    """Relative std of the mass (m · (1 + σ n))."""
    inertia_rel: Annotated[float, Field(ge=0, le=0.3, allow_inf_nan=False)] = 0.0
    """Relative std of the inertia (J · (1 + σ n), one draw)."""


class BatchSpec(StrictModel):
    """``[batch]``: how many perturbed copies, how densely to log them, how many to save."""

    size: Annotated[int, Field(ge=1, le=1_000_000)] = 1
    """Runs: run 0 nominal, runs 1… perturbed (`rotorlab run --batch N`)."""
    log_hz: Pos = 10.0
    """Log rate of a batch's time histories [Hz] (decimation; metrics do not depend on it)."""
    save_runs: Annotated[int, Field(ge=0)] = 10
    """How many runs (the first) keep their full time histories; 0 = metrics only. Only these
    are logged, so a batch's memory grows with them, not with its size (all runs keep their
    metrics, status and final state; recorded as `logged_runs` in the result)."""
    perturb: Perturbation = Field(default_factory=Perturbation)
    """`[batch.perturb]`: Gaussian perturbations of runs 1…."""


PAIR_SEPARATOR = "--"
"""Joins a case's and a variant's names in folder, row and chunk names. Names may not
contain it (nor start with ``-``), which makes ``<case>--<variant>`` name one pair only."""


class ChangeSet(StrictModel):
    """One ``[[cases]]`` or ``[[variants]]`` entry: a named set of changes to the scenario.

    ``set`` maps dotted keys to values, e.g. ``"controller.fl.dob" = false`` or a whole
    ``reference`` list; each case × variant is validated like a scenario of its own.
    """

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=60)]
    """Identifier (letters, digits, `_.-`; not `--`, which joins case and variant; unique
    ignoring upper/lower case), used in `runs/<case>--<variant>/`."""
    label: str = ""
    """Legend text (default: the name)."""
    description: str = ""
    """Free text for the report."""
    set: dict[str, Any] = Field(default_factory=dict)
    """Dotted keys → values applied to the scenario for this case/variant."""

    @field_validator("name")
    @classmethod
    def _no_separator(cls, v: str) -> str:
        if PAIR_SEPARATOR in v:
            raise ValueError(
                f"{v!r} contains {PAIR_SEPARATOR!r}, which separates the case and the variant "
                f"in folder and file names (runs/<case>{PAIR_SEPARATOR}<variant>/); rename it"
            )
        return v

    @property
    def title(self) -> str:
        return self.label or self.name


DEFAULT_CAMPAIGN_METRICS = (
    "rmse_position_m",
    "max_abs_error_m",
    "rmse_heading_deg",
    "itae_m_s2",
    "effort_N2_s",
    "saturation_s",
)


class CampaignSpec(StrictModel):
    """``[campaign]``: many dispersed runs per case × variant, with statistics.

    Every case × variant (a *cell*) flies ``runs`` runs; run 0 is the nominal scenario, runs
    1… draw the ``[campaign.dispersions]``. Run i of every cell sees the same draws, wind and
    sensor streams (common random numbers), so variants are compared run by run.
    """

    runs: Annotated[int, Field(ge=1, le=1_000_000)] = 100
    """Runs per cell (run 0 nominal); `rotorlab run --runs N` overrides it."""
    first_run: Annotated[int, Field(ge=0, lt=2**31)] = 0
    """The stream index of each cell's first run (run i uses `first_run + i`; only index 0
    is the nominal scenario). A tuning's held-out runs start at 1,000,000 so they never see
    a training run's draws."""
    chunk_runs: Annotated[int, Field(ge=1, le=100_000)] = 100
    """Runs per chunk: the unit that is run, stored and resumed (numbers do not depend on
    it; memory grows with it)."""
    baseline: str | None = None
    """The variant the others are compared with, run by run (default: the first)."""
    metrics: tuple[str, ...] = DEFAULT_CAMPAIGN_METRICS
    """The metrics summarised (any registered metric with an in-loop form); lower is better
    for every one."""
    log_hz: Annotated[float, Field(gt=0, le=1000, allow_inf_nan=False)] = 10.0
    """Rate of the decimated logs in `logs.zarr` [Hz] (position error, its envelope plot);
    the metrics do not depend on it."""
    bootstrap_resamples: Annotated[int, Field(ge=100, le=100_000)] = 2000
    """Bootstrap resamples of each confidence interval."""
    confidence: Annotated[float, Field(gt=0.5, lt=1.0, allow_inf_nan=False)] = 0.95
    """Confidence level of the intervals."""
    keep_worst: bool = True
    """Re-run the worst run of each cell with full logs (`worst/<cell>/`)."""
    dispersions: dict[str, DispersionSpec] = Field(default_factory=dict)
    """Dotted key → distribution (see docs/campaigns.md); keys a block declares dispersible."""

    @field_validator("metrics")
    @classmethod
    def _known_metrics(cls, v: tuple[str, ...]) -> tuple[str, ...]:
        ok = [m.name for m in METRICS.values() if m.from_totals is not None]
        for name in v:
            if name not in ok:
                raise ValueError(
                    f"unknown or windowed-only metric {name!r}; choose from {', '.join(ok)}"
                )
        if not v:
            raise ValueError("name at least one metric")
        return v


class TuneParameter(StrictModel):
    """One ``[tuning.parameters]`` entry: the search range of a dotted scenario key."""

    low: Annotated[float, Field(allow_inf_nan=False)]
    """Lower end of the range (in the key's own unit)."""
    high: Annotated[float, Field(allow_inf_nan=False)]
    """Upper end of the range."""
    log: bool = False
    """Search on a log scale (low > 0)."""

    @model_validator(mode="after")
    def _range(self) -> Self:
        if not self.high > self.low:
            raise ValueError(f"high = {self.high:g} must be > low = {self.low:g}")
        if self.log and self.low <= 0:
            raise ValueError(f"log = true needs low > 0, got {self.low:g}")
        return self


class TuningSpec(StrictModel):
    """``[tuning]``: tune gains (dotted keys) of every variant with the same budget and
    objective (see docs/tuning.md)."""

    parameters: dict[str, TuneParameter] = Field(default_factory=dict)
    """Dotted key → search range, tuned in every variant, e.g.
    ``"controller.pid.attitude_bandwidth_rad_s" = { low = 2, high = 40, log = true }``."""
    variant_parameters: dict[str, dict[str, TuneParameter]] = Field(default_factory=dict)
    """Variant name → extra keys tuned in that variant only (e.g. a nonlinear family's
    own parameters); list entries by index (``fal_alpha.0``)."""
    sampler: Literal["tpe", "cmaes", "nsga2", "random"] = "tpe"
    """Optuna's TPE, CMA-ES (`cmaes`), NSGA-II (a genetic algorithm) or random search."""
    variant_sampler: dict[str, Literal["tpe", "cmaes", "nsga2", "random"]] = Field(
        default_factory=dict
    )
    """Variant name → its own sampler (e.g. CMA-ES for a variant with many free gains); the
    others use `sampler`. The budget (`trials`) and the objective stay the same."""
    trials: Annotated[int, Field(ge=1, le=100_000)] = 48
    """Budget: trials per variant (`rotorlab tune --trials N` overrides it)."""
    batch: Annotated[int, Field(ge=1, le=1000)] = 8
    """Trials asked per generation and flown together as one compiled batch (CMA-ES's
    population, NSGA-II's generation)."""
    seed: Annotated[int, Field(ge=0, lt=2**31)] = 0
    """Seed of the sampler (each generation re-seeds from it, so a resumed study asks what
    an uninterrupted one would)."""
    metric: str = "itae_m_s2"
    """The metric of the objective (any metric with an in-loop form; lower is better)."""
    statistic: Literal["mean", "median", "p95", "max"] = "mean"
    """How the metric is summarised over the training runs (cases × train_runs)."""
    effort_weight: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """Added: weight × mean `effort_N2_s` over the training runs."""
    saturation_weight: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 0.0
    """Added: weight × mean `saturation_s` [s] over the training runs."""
    failure_penalty: Annotated[float, Field(ge=0, allow_inf_nan=False)] = 1000.0
    """Added: penalty × the fraction of training runs that failed (stopped early)."""
    train_runs: Annotated[int, Field(ge=1, le=10_000)] = 1
    """Runs per training case (run 0 nominal, runs 1… with `[campaign.dispersions]`)."""
    test_runs: Annotated[int, Field(ge=0, le=100_000)] = 20
    """Held-out runs per test case for the best trial (stream indices from 1,000,000: draws
    and seeds no training run saw)."""
    test_cases: tuple[ChangeSet, ...] = ()
    """Held-out conditions (e.g. other trajectories); default: the training cases."""

    @field_validator("metric")
    @classmethod
    def _known_metric(cls, v: str) -> str:
        ok = [m.name for m in METRICS.values() if m.from_totals is not None]
        if v not in ok:
            raise ValueError(f"unknown or windowed-only metric {v!r}; choose from {', '.join(ok)}")
        return v

    @model_validator(mode="after")
    def _some(self) -> Self:
        if not self.parameters and not self.variant_parameters:
            raise ValueError("parameters: name at least one")
        return self

    def sampler_of(self, variant: str) -> str:
        """The sampler of ``variant``."""
        return self.variant_sampler.get(variant, self.sampler)

    def space(self, variant: str) -> dict[str, TuneParameter]:
        """The keys tuned in ``variant``: the common ones, then its own."""
        return {**self.parameters, **self.variant_parameters.get(variant, {})}


class ReportSpec(StrictModel):
    """``[report]``: how a comparison (cases × variants) is summarised."""

    title: str = ""
    """Heading of report.md and comparison.md (default: the scenario name)."""
    windows_s: tuple[tuple[NonNeg, NonNeg], ...] = ()
    """Time windows [t0, t1) [s] of the comparison table; none: the whole run."""
    primary_metric: str = "rmse_position_m"
    """The metric the verdict ranks the variants by (per case and window); any registered
    metric (``rotorlab.experiments.metrics.METRICS``)."""
    assumptions: tuple[str, ...] = ()
    """Every assumption and erratum the reproduction relies on (copied into report.md)."""
    disturbance_plot: bool = False
    """Plot the disturbance observer's estimate next to the true terms (feedback-linearization)."""

    @field_validator("primary_metric")
    @classmethod
    def _known_metric(cls, v: str) -> str:
        if v not in METRICS:
            raise ValueError(f"unknown metric {v!r}; choose one of {', '.join(METRICS)}")
        return v

    @field_validator("windows_s")
    @classmethod
    def _ordered_windows(
        cls, v: tuple[tuple[float, float], ...]
    ) -> tuple[tuple[float, float], ...]:
        for k, (t0, t1) in enumerate(v):
            if not t1 > t0:
                raise ValueError(f"window {k}: t1 = {t1:g} s must be > t0 = {t0:g} s")
        return v
