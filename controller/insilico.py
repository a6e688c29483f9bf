"""In-silico experiments: many simulated trials of the competent mode against a control mode.

Like the paper's experiments (docs/method.md §2, 8, 9): trials alternate between the competent mode and the
control mode, each simulated fish (one seed of the population) is tested once, and the two treatments
are compared with the docs/method.md §8 statistics. The trials run in chunks on Dask (controller.sweeps: a
local cluster of this machine's cores by default, or any cluster); the result does not depend on the
number of workers or on where they ran (every trial's seed is fixed by its index).

Without a track file (no ``out_dir``) a trial's rows stay in memory and its summary is computed from them
(controller.memory_track): the same numbers as from the file, without writing and reading it back.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from controller.analysis.stats import compare_treatments
from controller.config import TanksideConfig, config_from_dict, config_to_dict
from controller.loop import run_unpaced, simulated_trial
from controller.modes import MODES, Mode


@dataclass(frozen=True)
class TrialSpec:
    index: int
    mode: str
    seed: int
    track_path: str | None


def plan_trials(control: str, n_trials: int, seed: int, out_dir: str | Path | None) -> list[TrialSpec]:
    """Alternate competent / control (competent first); trial i gets fish seed ``seed + i``."""
    specs = []
    for i in range(n_trials):
        mode = Mode.COMPETENT if i % 2 == 0 else control
        path = str(Path(out_dir) / f"trial-{i:04d}-{mode}-seed{seed + i}.hdf5") if out_dir else None
        specs.append(TrialSpec(i, mode, seed + i, path))
    return specs


ENGINES = ("auto", "compiled", "python")


def run_trial(cfg: TanksideConfig, spec: TrialSpec, *, series: bool = False, engine: str = "auto") -> dict:
    """One simulated trial of ``spec`` (its fish is the population's seed ``spec.seed``); its summary
    with ``trial_index`` and ``seed``. A track file only when ``spec.track_path`` is set.

    ``engine``: "compiled" runs the trial in the numba kernel (controller.sim.compiled_trial: the same
    summary, about 20 times faster), "python" steps TrialRun, "auto" compiles when no track file is
    wanted and numba is there.
    ``series``: return ``{"summary", "series", "body_size_mm"}`` instead, with the trial's figure arrays
    (controller.analysis.series.trial_series) for the results object."""
    from controller.sim import compiled_trial

    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    use_compiled = engine != "python" and compiled_trial.can_compile(spec.track_path, spec.mode)
    if engine == "compiled" and not use_compiled and spec.mode not in MODES:
        raise ValueError(f"the compiled engine runs the paper's modes only; leader {spec.mode!r} runs with "
                         "engine python or auto (docs/leaders.md)")
    if engine == "compiled" and not use_compiled:
        raise ValueError("the compiled engine needs numba and no track file")
    if use_compiled:
        run, rec = compiled_trial.run_seeded(cfg, spec.mode, spec.seed)
        track = compiled_trial.compiled_track(run, rec)
        from controller.analysis.summary import summarise

        summary = summarise(track, cfg)
    else:
        run = simulated_trial(cfg, spec.mode, spec.seed, spec.track_path, in_memory=spec.track_path is None)
        try:
            summary = run_unpaced(run)
        finally:
            run.cleanup()
        track = None
        if series and summary is not None:
            from controller.tracks import read_track

            track = run.writer.track() if spec.track_path is None else read_track(spec.track_path)
    arrays = None
    if series and summary is not None:
        from controller.analysis.series import trial_series

        arrays = trial_series(track, cfg, summary)
    summary = summary or {}
    summary["trial_index"] = spec.index
    summary["seed"] = spec.seed
    if not series:
        return summary
    traits = getattr(run.world, "traits", None)
    body_mm = round(10.0 * traits[0].body_length_cm, 3) if traits else None
    return {"summary": summary, "series": arrays, "body_size_mm": body_mm}


def run_trial_chunk(shared: dict, specs: list[TrialSpec]) -> list[dict]:
    """A chunk of trials on one worker: ``shared`` = {"config": config_to_dict(cfg), "series": bool,
    "engine": str}."""
    cfg = config_from_dict(shared["config"])
    with_series = bool(shared.get("series", False))
    engine = shared.get("engine", "auto")
    return [run_trial(cfg, s, series=with_series, engine=engine) for s in specs]


def run_trials(cfg: TanksideConfig, specs: list[TrialSpec], *, client=None, chunk: int | None = None,
               progress: bool = False, series: bool = False, on_chunk=None, engine: str = "auto") -> list[dict]:
    """The summaries of ``specs`` in order (``series``: summary and series records, see run_trial),
    run on ``client`` (a Dask client; None: here)."""
    from controller.sweeps import run_sweep

    shared = {"config": config_to_dict(cfg), "series": series, "engine": engine}
    return run_sweep(client, run_trial_chunk, shared, specs, chunk=chunk, progress=progress, on_chunk=on_chunk)


def run_experiment(cfg: TanksideConfig, control: str, n_trials: int, *, seed: int = 0,
                   workers: int | None = None, out_dir: str | Path | None = None, scheduler: str | None = None,
                   chunk: int | None = None, progress: bool = False, client=None, engine: str = "auto") -> dict:
    """Run the trials and compare the treatments. Returns {"control", "trials": [...], "comparison": {...}}.

    Runs on ``client`` if given, else on a Dask cluster opened here (controller.sweeps.sweep_client:
    ``scheduler``, else a local cluster of ``workers`` processes; ``workers=1``: in this process)."""
    from controller.sweeps import sweep_client

    if out_dir:
        Path(out_dir).mkdir(parents=True, exist_ok=True)
    specs = plan_trials(control, n_trials, seed, out_dir)
    if client is not None:
        summaries = run_trials(cfg, specs, client=client, chunk=chunk, progress=progress, engine=engine)
    else:
        with sweep_client(workers=workers if workers is None else min(workers, len(specs)),
                          scheduler=scheduler) as c:
            summaries = run_trials(cfg, specs, client=c, chunk=chunk, progress=progress, engine=engine)
    competent = [s for s in summaries if s.get("mode") == Mode.COMPETENT]
    controls = [s for s in summaries if s.get("mode") == control]
    comparison = compare_treatments(competent, controls) if competent and controls else {}
    return {"control": control, "trials": summaries, "comparison": comparison}
