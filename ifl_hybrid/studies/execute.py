"""Running a study: every variant x seed, resumable, one ``result.json`` per finished run.

Order: the dataset (generated once into the cache for a simulated study, linked into
``train/`` and ``test/`` for recorded files), then the centralised runs (in this process),
then the federated runs, one Flower simulation per (data folder, pool) running all of that
pool's unfinished runs one after the other (``runner.run_federated_batch``: one Ray start),
then the tracking runs (the models of the variants they name, same seed). With MLflow tracking
(``study run --tracking-uri``) the study is a parent run and each run done a child run.

A run is finished when STUDY/results/PROFILE/runs/VARIANT/seedK/result.json exists;
``study run`` again skips it. An interrupted federated run resumes from its last round
(its ``state.npz``); an interrupted centralised or tracking run starts again.
"""

from __future__ import annotations

import fnmatch
import json
import math
import os
import shutil
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

from ifl_hybrid.atomic_io import write_json_atomic
from ifl_hybrid.errors import ConfigError, IflHybridError
from ifl_hybrid.experiment_log import TrackedRun, report_metrics, start_run
from ifl_hybrid.provenance import run_metadata
from ifl_hybrid.studies.spec import STUDY_KEYS, Study, Variant, study_config

RESULT_FILE = "result.json"


def default_cache(study: Study) -> Path:
    """Where generated and linked datasets live: STUDY/../.cache (git-ignored)."""
    return Path(os.environ.get("IFL_HYBRID_STUDY_CACHE", study.folder.parent / ".cache"))


def data_folder(study: Study, variant: Variant, cache: Path) -> Path:
    """The dataset folder of ``variant``: generated (sim) or linked (files) on first use."""
    ds = study.dataset
    if ds.get("kind", "sim") == "sim":
        side = str(variant.settings.get("side", ds.get("arm", "left")))
        seed = int(ds.get("seed", 0))
        plant = str(ds.get("plant", "default"))
        # the plant variant is part of the name: a dataset of another plant is never reused
        folder = cache / f"sim-{side}-{study.data_profile}-seed{seed}-{plant}"
        if not (folder / "manifest.json").is_file():
            from ifl_hybrid.sim import generate_dataset

            tmp = folder.with_name(folder.name + ".partial")
            shutil.rmtree(tmp, ignore_errors=True)
            print(f"study {study.name}: generating the {study.data_profile} simulated {side}-arm dataset "
                  f"({plant} plant) -> {folder}", flush=True)
            generate_dataset(tmp, side=side, profile=study.data_profile, seed=seed, progress=True, plant=plant)
            shutil.rmtree(folder, ignore_errors=True)
            tmp.rename(folder)
        return folder
    src = (study.folder / str(ds["path"])).resolve()
    if not src.is_dir():
        raise ConfigError(f"{study.folder / 'study.toml'}: [dataset] path {ds['path']!r} -> {src}: no such folder")
    from ifl_hybrid.data import expand_paths

    files = {f.name: f for f in expand_paths([src])}
    test = [str(t) for t in ds.get("test", [])]
    missing = [t for t in test if t not in files]
    if not test or missing:
        raise ConfigError(f"{study.folder / 'study.toml'}: [dataset] test must name files of {src}"
                          + (f"; not found: {', '.join(missing)}" if missing else ""))
    folder = cache / f"files-{study.name}"
    for sub, names in (("train", [n for n in files if n not in test]), ("test", test)):
        d = folder / sub
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        for n in names:
            (d / n).symlink_to(files[n])
    return folder


def run_settings(study: Study, variant: Variant, seed: int, data: Path, device: str) -> dict[str, Any]:
    """The run-config keys of one run (study-only keys left out)."""
    s = {k: v for k, v in variant.settings.items() if k not in STUDY_KEYS}
    s |= {"data_dir": str(data), "seed": seed, "out": str(study.run_dir(variant, seed)), "device": device}
    if study.dataset.get("kind") == "files":
        s["pool"] = "files"
        if study.dataset.get("file_rate"):
            s["file_rate"] = float(study.dataset["file_rate"])
    return s


def device_name(device: str) -> str:
    """The device a run trains on, in words: ``cpu`` or ``cuda:0 (NVIDIA H100 ...)``."""
    import torch

    from ifl_hybrid.training import resolve_device

    d = resolve_device(device)
    if d.type == "cuda":
        return f"{d} ({torch.cuda.get_device_name(d)})"
    try:
        model = next(ln.split(":", 1)[1].strip() for ln in Path("/proc/cpuinfo").read_text().splitlines()
                     if ln.startswith("model name"))
    except (OSError, StopIteration):
        model = "unknown CPU"
    return f"cpu ({model}, {os.cpu_count()} cores)"


def _result(study: Study, variant: Variant, seed: int, payload: dict[str, Any], device: str) -> dict[str, Any]:
    out = {"study": study.name, "profile": study.profile, "variant": variant.name, "method": variant.method,
           "model": variant.model, "pool": variant.pool, "seed": seed, "device": device_name(device)} | payload
    out["provenance"] = run_metadata()
    write_json_atomic(study.run_dir(variant, seed) / RESULT_FILE, out)
    return out


def train_centralised(settings: dict[str, Any], central_epochs: int, tracked: TrackedRun | None = None
                      ) -> dict[str, Any]:
    """One silo holding every file of the pool: ``train_on_files`` over all of them (an identified
    prior fitted on them), tested on the pool's test set; ``tracked``: its MLflow run (config, per-epoch
    loss, test figures, the model)."""
    from ifl_hybrid.centralised import train_on_files
    from ifl_hybrid.checkpoint import save_checkpoint
    from ifl_hybrid.data.windows import file_windows
    from ifl_hybrid.federated.pools import build_pool
    from ifl_hybrid.training import evaluate, prior_report

    fcfg = study_config(settings, "study")
    fed = fcfg.fed
    cfg = replace(fcfg, train=replace(fcfg.train, epochs=int(central_epochs)), federation=None)
    pool = build_pool(fed.pool, fed.data_dir)
    files = list(dict.fromkeys(p.path for c in pool.clients for p in c.pieces))
    tracked = tracked or TrackedRun()
    tracked.log_config(cfg)
    arm, model, split, res = train_on_files(cfg, files, progress=False, validate=False, on_epoch=tracked.log_epoch)
    prior = model.reference_prior(arm)
    test = file_windows(list(pool.test_files), arm, cfg.data, prior)
    report = evaluate(model, test, arm.short_joint_names)
    folder = save_checkpoint(Path(fed.out) / "model", model, config=cfg,
                             metrics={"train": res.to_dict(), "test": report},
                             inputs={"files": [str(f) for f in files], "test_files": [str(f) for f in pool.test_files]})
    prior_test = prior_report(test, arm.short_joint_names)
    tracked.log_metrics(report_metrics(report, "test") | report_metrics(prior_test, "test_prior"), step=res.epochs)
    tracked.log_artifacts([folder], under="model")
    n, epochs = len(split.train), int(central_epochs)
    steps = epochs * math.ceil(n / cfg.train.batch_size)
    regime = {"windows_per_client": float(n), "local_steps_per_round": float(steps), "global_steps": float(steps),
              "passes_per_sample": float(epochs), "rounds": 1.0}  # one silo, one "round" of all its epochs
    return {"test": report, "prior_test": prior_test | {"name": prior.name},
            "train_windows": n, "window_passes": res.window_passes, "seconds": res.seconds, "regime": regime}


def track_models(study: Study, variant: Variant, seed: int) -> dict[str, Any]:
    """pd, prior, the named variants' models (this seed) and the oracle on one motion of the as-built arm."""
    from ifl_hybrid.control.experiment import plan_motion, track
    from ifl_hybrid.robot import load_arm
    from ifl_hybrid.sim.workspaces import Workspace

    s = variant.settings
    side = str(s.get("side", "left"))
    first, second = (float(x) for x in str(s.get("workspace", "15,70")).split(","))
    nominal = load_arm("baxter", side=side)
    motion = plan_motion(nominal, Workspace(first, second, side), str(s.get("motion", "square")),
                         float(s.get("duration", 6.0)), int(study.dataset.get("seed", 0)))
    runs = []
    for ref in s.get("models", []):
        d = study.run_dir(study.variant(ref), seed) / "model"
        if not (d / "model.pt").is_file():
            raise ConfigError(f"tracking {variant.name}: {d} holds no model (run variant {ref!r} first)")
        runs.append(str(d))
    t0 = time.perf_counter()
    labels = ["pd", "prior", *s.get("models", []), "plant"]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"tracking {variant.name}: two of the models {labels} share a name")
    results, rollouts = track(side, motion, ["pd", "prior", *runs, "plant"], names=labels)
    if seed == 0:
        from ifl_hybrid.control.tracking import plot_tracking

        plot_tracking(study.run_dir(variant, seed) / "tracking.png", nominal, motion, rollouts,
                      f"{s.get('motion', 'square')} p{first:g}_t{second:g}, {side} arm, seed {seed}")
    return {"tracking": results, "seconds": time.perf_counter() - t0}


def plan_runs(study: Study, only: list[str] | None = None) -> list[tuple[Variant, int]]:
    """(variant, seed) of every run to do, in study order; ``only``: name patterns (fnmatch)."""
    out = []
    for v in study.variants:
        if only and not any(fnmatch.fnmatch(v.name, pat) for pat in only):
            continue
        for seed in range(study.seeds):
            out.append((v, seed))
    return out


def is_done(study: Study, variant: Variant, seed: int) -> bool:
    """Whether the run of ``variant`` with ``seed`` has its result file."""
    return (study.run_dir(variant, seed) / RESULT_FILE).is_file()


def run_study(study: Study, only: list[str] | None = None, device: str = "auto", cache: Path | None = None,
              ray_address: str = "", tracked: TrackedRun | None = None) -> dict[str, int]:
    """Every unfinished run of the study; returns counts of done / skipped / failed runs.

    ``ray_address``: the federated runs' clients on that running Ray cluster (``federation.ray-address``).
    ``tracked``: the study's MLflow run; each run done here is its child run ``VARIANT/seedK``
    (``ifl_hybrid.experiment_log``)."""
    parent = tracked or TrackedRun()

    def child(v: Variant, seed: int, kind: str) -> TrackedRun:
        return start_run(parent.child(f"{v.name}/seed{seed}"), v.name, kind=kind,
                         tags={"ifl_hybrid.variant": v.name, "ifl_hybrid.seed": seed, "ifl_hybrid.study": study.name,
                               "ifl_hybrid.profile": study.profile})

    from ifl_hybrid.federated.runner import run_federated_batch
    from ifl_hybrid.federated.state import STATE_FILE, load_state

    cache = cache or default_cache(study)
    todo = plan_runs(study, only)
    counts = {"planned": len(todo), "skipped": 0, "done": 0, "failed": 0}
    pending = []
    for v, seed in todo:
        if is_done(study, v, seed):
            counts["skipped"] += 1
        else:
            pending.append((v, seed))
    print(f"study {study.name} ({study.profile}): {len(todo)} runs, {counts['skipped']} already done, "
          f"{len(pending)} to run", flush=True)
    write_json_atomic(study.results / "study-config.json", {"study": study.raw, "profile": study.profile,
                                                            "seeds": study.seeds, "provenance": run_metadata()})
    k = 0

    def line(v: Variant, seed: int, text: str) -> None:
        nonlocal k
        k += 1
        print(f"[{k}/{len(pending)}] {v.name} seed {seed}: {text}", flush=True)

    for v, seed in [p for p in pending if p[0].method == "centralised"]:
        data = data_folder(study, v, cache)
        t0 = time.perf_counter()
        try:
            epochs = int(v.settings.get("central_epochs", v.settings.get("rounds", 10)))
            with child(v, seed, "centralised") as run:
                r = _result(study, v, seed, train_centralised(run_settings(study, v, seed, data, device), epochs,
                                                              run), device)
            counts["done"] += 1
            line(v, seed, f"test MAE {r['test']['mean_mae']:.4f} N m ({time.perf_counter() - t0:.0f} s)")
        except IflHybridError as exc:
            counts["failed"] += 1
            line(v, seed, f"failed: {exc}")
    groups: dict[tuple[str, str], list[tuple[Variant, int, Any, bool]]] = {}
    for v, seed in [p for p in pending if p[0].federated]:
        data = data_folder(study, v, cache)
        cfg = study_config(run_settings(study, v, seed, data, device) | ({"ray_address": ray_address}
                                                                          if ray_address else {}),
                           f"{study.name}/{v.name}")
        state = Path(cfg.fed.out) / STATE_FILE
        resume = state.is_file() and 0 < load_state(cfg.fed.out).round < cfg.fed.rounds
        if state.is_file() and not resume:
            state.unlink()  # finished but its result was not written, or an empty state: run it again
        groups.setdefault((cfg.fed.data_dir, cfg.fed.pool), []).append((v, seed, cfg, resume))
    for (_, pool), runs in groups.items():
        print(f"study {study.name}: pool {pool}: {len(runs)} federated run(s) in one simulation", flush=True)
        t0 = time.perf_counter()
        outcomes = run_federated_batch([(cfg, resume) for _, _, cfg, resume in runs], force=True,
                                       tracking=[parent.child(f"{v.name}/seed{seed}") for v, seed, _, _ in runs])
        for (v, seed, _, _), res in zip(runs, outcomes, strict=True):
            if isinstance(res, Exception):
                counts["failed"] += 1
                line(v, seed, f"failed: {res}")
                continue
            r = _result(study, v, seed, {"test": res["test"], "prior_test": res.get("prior_test"),
                                         "rounds": res["rounds"], "seconds": res.get("total_s"),
                                         "median_round_s": res.get("median_round_s"),
                                         **{k: res.get(k) for k in ("regime", "learning_curve", "optimizer_state")}},
                        device)
            counts["done"] += 1
            line(v, seed, f"test MAE {r['test']['mean_mae']:.4f} N m")
        print(f"study {study.name}: pool {pool} took {time.perf_counter() - t0:.0f} s", flush=True)
    for v, seed in [p for p in pending if p[0].method == "tracking"]:
        try:
            with child(v, seed, "tracking") as run:
                r = _result(study, v, seed, track_models(study, v, seed), "cpu")
                run.log_metrics({f"{m}.{k}": x for m, res in r["tracking"].items() for k, x in res.items()
                                 if isinstance(x, int | float)})
                run.log_artifacts(sorted(study.run_dir(v, seed).glob("*.png")), under="plots")
            counts["done"] += 1
            ee = ", ".join(f"{m} {x['ee_rms_mm']:.3f}" for m, x in r["tracking"].items())
            line(v, seed, f"EE RMS mm: {ee}")
        except IflHybridError as exc:
            counts["failed"] += 1
            line(v, seed, f"failed: {exc}")
    return counts


def load_results(study: Study) -> dict[str, list[dict[str, Any]]]:
    """By variant name: its finished runs' result.json, by seed (only seeds < study.seeds)."""
    out: dict[str, list[dict[str, Any]]] = {}
    for v in study.variants:
        rows = []
        for seed in range(study.seeds):
            f = study.run_dir(v, seed) / RESULT_FILE
            if f.is_file():
                rows.append(json.loads(f.read_text()))
        out[v.name] = rows
    return out
