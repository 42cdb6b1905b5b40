"""The server side of a federated run in plain Python: model, round plan, aggregation, records.

``server_app.py`` drives a ``Coordinator`` from Flower's strategy hooks:

- ``order_clients``: the clients the nodes say they are, in pool order (-> node ids);
- ``plan(round)``: which clients train (``sample_clients``) and each one's ``LocalTask``;
- ``aggregate(round, updates, round_s, rejected)``: checks every reply (``validation.py``),
  leaves out the bad ones and aggregates the rest with the plain ``strategies.aggregate``, or
  skips the round (the previous global model kept) when fewer than ``min-replies`` are valid;
- ``after_round(round, arrays)``: test-set evaluation every ``eval_every`` rounds and at the
  end, the server checkpoint (``state.py``), the per-round CSV, one progress line;
- ``validation_due`` / ``record_validation``: every ``val-every`` rounds the global model's MAE on
  every client's validation block (their window-weighted mean; never the test files);
- ``finish()``: the final global model as a checkpoint (RUN/model), RUN/summary.json (with the run's
  regime and learning curve) and RUN/learning_curve.png;
- ``tracked`` (``--tracking-uri``): the run's MLflow run, given the config when the Coordinator
  starts, every round's row (``log_round``) and, from ``log_outputs()``, the run folder.

Evaluation is server-side on the replicated, public test set (the paper asks one
client; every client holds the same files, so the figures are the same).
"""

from __future__ import annotations

import json
import math
import statistics
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ifl_hybrid.atomic_io import write_json_atomic, write_text_atomic
from ifl_hybrid.checkpoint import save_checkpoint
from ifl_hybrid.config.federation import parse_faults
from ifl_hybrid.data.windows import WindowSet, file_windows
from ifl_hybrid.errors import ConfigError, IflHybridError
from ifl_hybrid.experiment_log import RUN_ID_FILE, TrackedRun, Tracking, report_metrics, start_run
from ifl_hybrid.federated.faults import fault_for
from ifl_hybrid.federated.local import LocalTask, load_arm_cached
from ifl_hybrid.federated.pools import build_pool
from ifl_hybrid.federated.regime import learning_curve, plot_learning_curves, regime
from ifl_hybrid.federated.secure_training import apply_weighted_sum
from ifl_hybrid.federated.state import (
    METRICS_FILE,
    ServerState,
    fingerprint,
    load_state,
    save_state,
    write_metrics_csv,
)
from ifl_hybrid.federated.strategies import (
    CUBE_STRATEGIES,
    Aggregate,
    ClientUpdate,
    aggregate,
    client_seed,
    mean_control,
    round_weights,
    sample_clients,
    server_step,
    weight_cap,
)
from ifl_hybrid.federated.validation import (
    Rejection,
    arm_reachable_box,
    check_arrays,
    check_description,
    check_update,
    count_kinds,
)
from ifl_hybrid.models.hybrid import HybridModel, build_model
from ifl_hybrid.models.linear_stage import StageFit, StageWeighting
from ifl_hybrid.models.scaling import paper_scaling
from ifl_hybrid.prior.choice import PriorConfig
from ifl_hybrid.training import evaluate, prior_report

LEARNING_CURVE_FILE = "learning_curve.png"
"""RUN/learning_curve.png: the global model's validation and test MAE against the round."""
STAGE_FIT_FILE = "linear_stage.json"
"""RUN/linear_stage.json: the linear stage's ridge and residual figures per joint, solved in round 0."""
CLIENTS_FILE = "clients.json"
"""RUN/clients.json: the clients in the order of the run's first start (a resumed deployment keeps it)."""
SERVER_LOG = "server.log"
"""RUN/server.log: the server's progress lines (rounds, rejections, round 0), each with its UTC time; a resumed
run appends to it."""
PRIOR_FIT_FILE = "prior_fit.json"
"""RUN/prior_fit.json: an identified prior's parameters, solved in round 0 from the clients' statistics."""


class FederatedRunError(IflHybridError):
    """A federated run failed (no round could be aggregated, or the run did not complete)."""


def short_name(name: str, width: int = 24) -> str:
    """A client name for the one-line round report: long names (a recording's file stem) cut to
    ``width`` characters with ``~`` (metrics.csv keeps the whole names)."""
    return name if len(name) <= width else name[: width - 1] + "~"


def union_seconds(intervals: list[tuple[float, float]]) -> float:
    """Total length of the union of [start, end] intervals, s."""
    total, cur_a, cur_b = 0.0, None, None
    for a, b in sorted(intervals):
        if cur_b is None or a > cur_b:
            if cur_b is not None:
                total += cur_b - cur_a  # type: ignore[operator]
            cur_a, cur_b = a, b
        else:
            cur_b = max(cur_b, b)
    if cur_b is not None:
        total += cur_b - cur_a  # type: ignore[operator]
    return total


class Coordinator:
    """Server-side state and decisions of one federated run (``cfg``: a federated config.RunConfig)."""

    def __init__(self, cfg: Any, resume: bool = False, started: float | None = None,
                 tracking: Tracking | None = None) -> None:
        self.cfg, self.started = cfg, started if started is not None else time.time()
        self.fed = fed = cfg.fed
        self.out = Path(fed.out)
        self.robot = cfg.robot
        self.arm = load_arm_cached(self.robot)
        fit = None
        if resume and (self.out / PRIOR_FIT_FILE).is_file():
            fit = json.loads((self.out / PRIOR_FIT_FILE).read_text())
        # the weights do not depend on the prior: an identified prior is set after round 0 (set_prior_fit)
        self.model = build_model(cfg.model, paper_scaling(self.arm, cfg.model.residual_fraction), seed=cfg.seed,
                                 window=cfg.data.window, prior=cfg.prior if fit or not cfg.prior.identified
                                 else PriorConfig("nominal", cfg.prior.spring), prior_fit=fit)
        self.pool = build_pool(fed.pool, fed.data_dir) if fed.data_dir else None
        self.fp = fingerprint(cfg.weights_config())
        if resume:
            self.state = load_state(self.out)
            if self.state.fingerprint != self.fp:
                raise ConfigError(f"{self.out}: its state was written by another configuration; resume with the "
                                  "run's own config (only rounds, eval-every and run settings may change)")
            self._load(self.state.arrays)
        else:
            self.state = ServerState(0, self.arrays(), self.fp, [])
        self.resumed_at = self.state.round
        self.names: list[str] = []
        self._test: WindowSet | None = None
        self._prior: dict[str, Any] | None = None
        self._pending: dict[int, dict[str, Any]] = {}
        self._velocity: dict[int, dict[str, np.ndarray]] = {}  # a round's server-momentum velocity, till saved
        # a round's SCAFFOLD c and the clients' c_i, till saved
        self._controls: dict[int, tuple[dict[str, np.ndarray], dict[str, dict[str, np.ndarray]]]] = {}
        self.startup_s: float | None = None
        self.faults = parse_faults(fed.faults)
        self.tracked = self._start_tracking(tracking, resume)

    def _start_tracking(self, tracking: Tracking | None, resume: bool) -> TrackedRun:
        """The run's MLflow run (``ifl_hybrid.experiment_log``; RUN/mlflow_run_id keeps its id, so ``--resume``
        continues it), or one that logs nothing."""
        saved = self.out / RUN_ID_FILE
        run_id = saved.read_text().strip() if resume and saved.is_file() else None
        run = start_run(tracking, self.out.name, kind="federate", config=self.cfg, run_id=run_id,
                        tags={"ifl_hybrid.run_folder": self.out.resolve(), "ifl_hybrid.strategy": self.fed.strategy,
                              "ifl_hybrid.resumed_at": self.state.round or None})
        if run.active:
            write_text_atomic(saved, str(run.run_id))
        return run

    def say(self, line: str) -> None:
        """One line of the run's progress: printed (Flower streams a deployment's to ``flwr run``) and appended
        to RUN/server.log with its UTC time, which outlives a lost stream (a SuperLink that died mid-run)."""
        print(line, flush=True)
        stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self.out.mkdir(parents=True, exist_ok=True)
        with open(self.out / SERVER_LOG, "a", encoding="utf-8") as f:
            f.write(f"{stamp} {line}\n")

    def min_replies(self) -> int:
        """Valid replies a round needs to be aggregated: ``min-replies``, or ceil(clients per round / 2)."""
        return int(self.fed.min_replies) or math.ceil(self.fed.clients_per_round / 2)

    # ------------------------------------------------------------------ prior
    def needs_identification(self) -> bool:
        """An identified prior not yet fitted: round 0 collects the clients' statistics."""
        return self.cfg.prior.identified and self.model.prior_fit is None

    def set_prior_fit(self, fit: dict[str, Any]) -> None:
        """The identified prior solved from the summed statistics: kept in RUN/prior_fit.json (resume),
        sent in every task, saved with the model."""
        write_json_atomic(self.out / PRIOR_FIT_FILE, fit)
        self.model.prior_config, self.model.prior_fit = self.cfg.prior, fit
        self._test = None

    def needs_stage(self) -> bool:
        """A hybrid whose linear stage is not fitted yet: round 0 collects the clients' stage statistics."""
        return isinstance(self.model, HybridModel) and not self.model.stage_fitted

    def set_stage(self, fit: StageFit) -> None:
        """The linear stage solved from the summed statistics: fixed in the global weights the first round
        sends (and so in every checkpoint); its figures in RUN/linear_stage.json."""
        assert isinstance(self.model, HybridModel)
        self.model.set_stage(fit)
        self.state = replace(self.state, arrays=self.arrays())
        write_json_atomic(self.out / STAGE_FIT_FILE, {
            "ridge": fit.ridge.tolist(), "rms_before": fit.rms_before.tolist(),
            "residual_scale": fit.residual_scale.tolist(), "cv_rms": fit.cv_rms.tolist(),
            "huber_passes": fit.huber_passes,
            "huber_delta": None if fit.huber_delta is None else fit.huber_delta.tolist(),
            "joints": list(self.model.scaling.joint_names)})
        self._test = None

    # ------------------------------------------------------------------ weights
    def frozen_arrays(self) -> list[str]:
        """The global arrays fixed by the server and never aggregated: the model's buffers (the linear stage)."""
        names = set(self.model.state_dict())
        return sorted(k for k, _ in self.model.named_buffers() if k in names)

    def arrays(self) -> dict[str, np.ndarray]:
        """Copies of the global model's weights, by state-dict name."""
        return {k: v.detach().cpu().numpy().copy() for k, v in self.model.state_dict().items()}

    def trainable_arrays(self) -> dict[str, np.ndarray]:
        """The global arrays the clients train (every one but ``frozen_arrays``): what a control variate holds."""
        fixed = set(self.frozen_arrays())
        return {k: v for k, v in self.state.arrays.items() if k not in fixed}

    def correction(self, client: str) -> dict[str, np.ndarray] | None:
        """SCAFFOLD's c - c_i for ``client`` from the last aggregated round (c_i: the client's control of the
        last round it trained, zeros before it has one; {} before the first round: no correction yet);
        None without drift correction."""
        if self.fed.drift_correction != "scaffold":
            return None
        c, own = self.state.control, self.state.client_controls.get(client, {})
        return {k: (np.asarray(v, np.float64) - np.asarray(own[k], np.float64)).astype(np.float32)
                if k in own else np.array(v, np.float32) for k, v in c.items()}

    def _load(self, arrays: dict[str, np.ndarray]) -> None:
        self.model.load_state_dict({k: torch.from_numpy(np.array(v)) for k, v in arrays.items()}, strict=True)

    # ------------------------------------------------------------------ clients
    def expected_clients(self) -> int:
        """Number of clients in the run (the pool's, else ``expected-clients``)."""
        return len(self.pool) if self.pool is not None else int(self.fed.expected_clients)

    def query_task(self, prior_fit: dict[str, Any] | None = None,
                   stage_pass: StageWeighting | None = None) -> LocalTask:
        """What a query (who are you; round 0: your identification or stage statistics) sends: the run's
        tables; ``prior_fit``: a fit to send instead of the run's (a robust pass of the identification);
        ``stage_pass``: the weighting of a robust pass of the linear stage."""
        task = self.base_task()
        if prior_fit is not None:
            task = replace(task, prior={**task.prior, "fit": prior_fit})
        return task if stage_pass is None else replace(task, stage_pass=stage_pass.to_dict())

    def base_task(self) -> LocalTask:
        """The run's sub-configs as a client receives them (no per-round values yet)."""
        c = self.cfg
        return LocalTask(robot=c.robot.as_dict(), data=c.data.to_dict(),
                         prior={"config": c.prior.to_dict(), "fit": self.model.prior_fit}, model=c.model.to_dict(),
                         train=c.train.to_dict(), federation=c.fed.to_dict(), run=str(self.out))

    def order_clients(self, identities: list[tuple[int, str, int]]) -> list[int | None]:
        """(index, name, node id) of every node that answered -> node ids in client order; checks the pool's
        names. The first run of a folder records the order (RUN/clients.json); a resumed deployment keeps it
        (``known_clients``): a robot that did not answer is None, absent from the rounds that sample it."""
        names = [n for _, n, _ in identities]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise FederatedRunError(f"several nodes claim to be client {', '.join(dup)}")
        ordered = sorted(identities, key=lambda t: (t[0] if t[0] >= 0 else 1 << 30, t[1]))
        if self.pool is not None:
            want = [c.name for c in self.pool.clients]
            if [n for _, n, _ in ordered] != want:
                raise FederatedRunError(f"the nodes are clients {[n for _, n, _ in ordered]}, the pool {want}")
        self.startup_s = time.time() - self.started
        known = self.known_clients()
        if known is None:
            self.names = [n for _, n, _ in ordered]
            write_json_atomic(self.out / CLIENTS_FILE, {"clients": self.names})
            return [node for _, _, node in ordered]
        strangers = sorted(set(names) - set(known))
        if strangers:
            raise FederatedRunError(f"node(s) claiming to be {', '.join(strangers)} joined the resumed run, whose "
                                    f"clients are {', '.join(known)} ({self.out / CLIENTS_FILE})")
        self.names = known
        node = {n: nid for _, n, nid in ordered}
        absent = [n for n in known if n not in node]
        if absent:
            self.say(f"resumed without {', '.join(absent)}: no node answered for them; the rounds that sample them "
                     "go on without their replies")
        return [node.get(n) for n in known]

    def known_clients(self) -> list[str] | None:
        """A resumed deployment's clients, in the order the run started with (RUN/clients.json), or None (a
        fresh run, a simulation, or a folder from before the file)."""
        path = self.out / CLIENTS_FILE
        if not self.resumed_at or self.pool is not None or not path.is_file():
            return None
        return [str(n) for n in json.loads(path.read_text())["clients"]]

    def plan(self, server_round: int) -> list[tuple[int, LocalTask]]:
        """(client position, task) for each client sampled in ``server_round``."""
        c, seed = self.fed, self.cfg.seed
        n = len(self.names)
        idx = sample_clients(n, c.clients_per_round, seed, server_round)
        used = np.zeros(n, dtype=int)
        if c.online:
            for r in range(1, server_round + 1):
                used[sample_clients(n, c.clients_per_round, seed, r)] += 1
            used = np.minimum(used, c.online_segments)
        base = self.base_task()
        return [(int(i), LocalTask(**{**asdict(base), "seed": client_seed(seed, server_round, int(i)),
                                      "segments_used": int(used[i]),
                                      "fault": fault_for(self.faults, self.names[i], int(i), server_round)}))
                for i in idx]

    # ------------------------------------------------------------------ rounds
    def validation_due(self, server_round: int) -> bool:
        """Whether the global model is validated on the clients' blocks after ``server_round``: every
        ``val-every`` rounds (0: every ``eval-every``, the test evaluations' rounds) and after the last."""
        every = int(self.fed.val_every) or int(self.fed.eval_every)
        return server_round % every == 0 or server_round == self.fed.rounds

    def record_validation(self, server_round: int, per_client: list[tuple[float, int]], asked: int) -> float | None:
        """The global model's validation MAE after ``server_round``: the clients' (mean MAE N m, windows)
        weighted by their windows (the MAE over all their validation windows together); None when no
        client with validation windows replied. Kept for the round's row (``global_val_mae``, and
        ``global_val_clients``: clients that replied, of ``asked``)."""
        got = [(m, n) for m, n in per_client if n > 0 and math.isfinite(m)]
        total = sum(n for _, n in got)
        mae = sum(m * n for m, n in got) / total if total else None
        rec = self._pending.setdefault(server_round, {"round": server_round})
        rec |= {"global_val_mae": mae, "global_val_clients": f"{len(per_client)}/{asked}"}
        return mae

    def check(self, updates: list[ClientUpdate]) -> tuple[list[ClientUpdate], list[Rejection]]:
        """The updates that pass ``validation.check_update`` against this round's global arrays, and
        the rejections of the others (cube checks for the cube strategies only: others ignore cubes)."""
        good, bad = [], []
        trainable = self.trainable_arrays() if self.fed.drift_correction == "scaffold" else None
        for u in updates:
            found = check_update(u.name, u.arrays, u.windows, u.cube, self.state.arrays,
                                 max_update_norm=self.fed.max_update_norm, **self._cube_checks())
            if found is None and trainable is not None:
                wrong = check_arrays(dict(u.control or {}), trainable)
                found = Rejection(u.name, wrong[0], f"control variate: {wrong[1]}") if wrong else None
            (bad.append(found) if found else good.append(u))
        return good, bad

    def _cube_checks(self) -> dict[str, Any]:
        """The run's cube checks as ``validation.check_description``'s arguments (box, min_volume, cubes)."""
        c = self.fed
        cubes = c.strategy in CUBE_STRATEGIES
        return {"box": arm_reachable_box(self.robot) if cubes and c.cube_checks else None,
                "min_volume": c.cube_min_volume if c.cube_checks else 0.0, "cubes": cubes}

    def aggregate(self, server_round: int, updates: list[ClientUpdate], round_s: float,
                  rejected: list[Rejection] | None = None) -> Aggregate | None:
        """Check the round's updates, aggregate the valid ones with the run's strategy (None: the
        round is skipped, fewer than ``min_replies()`` valid) and keep the round's figures."""
        c = self.fed
        valid, bad = self.check(updates)
        record = self._round_head(server_round, valid, [*(rejected or []), *bad])
        if record is None:
            return None
        agg = aggregate(c.strategy, valid, low=c.cube_low, high=c.cube_high, max_weight=self.max_weight(),
                        robust=c.robust, trim=c.trim, reference=self.state.arrays, dp_clip=c.dp_clip,
                        frozen=self.frozen_arrays())
        agg = self._server_step(server_round, agg)
        if c.drift_correction == "scaffold":
            clients = {**self.state.client_controls, **{u.name: dict(u.control or {}) for u in valid}}
            self._controls[server_round] = (mean_control(agg, valid), clients)
        self._record_aggregate(server_round, valid, agg, round_s, record)
        if c.save_replies:
            self._save_replies(server_round, sorted(valid, key=lambda u: (u.index, u.name)), agg)
        return agg

    def _round_head(self, server_round: int, valid: list[ClientUpdate], rejected: list[Rejection]
                    ) -> dict[str, Any] | None:
        """The round's rejections, printed and kept in its row; None when the round is skipped (fewer than
        ``min_replies()`` valid replies: the previous global model is kept), else the row so far."""
        rejected = sorted(rejected, key=lambda x: x.client)
        for rej in rejected:
            self.say(f"round {server_round}: rejected {rej}")
        record = {"round": server_round, "rejected": [f"{x.client}:{x.kind}" for x in rejected],
                  "rejected_kinds": [f"{k}={n}" for k, n in count_kinds(rejected).items()],
                  "rejections": [str(x) for x in rejected], "valid": len(valid)}
        if len(valid) >= self.min_replies():
            return record
        record |= {"skipped": 1, "clients": [u.name for u in sorted(valid, key=lambda u: u.index)]}
        self.say(f"round {server_round}: skipped, {len(valid)} valid replies < min-replies {self.min_replies()}; "
                 "the previous global model is kept")
        self._pending[server_round] = record
        return None

    # ------------------------------------------------------------------ secure rounds (secure_training.py)
    def secure_weights(self, described: list[ClientUpdate]) -> tuple[list[ClientUpdate], list[Rejection],
                                                                      dict[str, float]]:
        """A secure round's first step on the server: the sampled clients' descriptions (windows, cube; no
        arrays) checked as a plain reply's windows and cube would be, and the weights of those that pass
        (the strategy's, capped), by name. ``secure_sum`` needs at least 3 of them."""
        c = self.fed
        checks = self._cube_checks()
        good, bad = [], []
        for u in sorted(described, key=lambda u: (u.index, u.name)):
            found = check_description(u.name, u.windows, u.cube, **checks)
            (bad.append(found) if found else good.append(u))
        if not good:
            return good, bad, {}
        w = round_weights(c.strategy, good, low=c.cube_low, high=c.cube_high, max_weight=self.max_weight())
        return good, bad, {u.name: float(x) for u, x in zip(good, w, strict=True)}

    def aggregate_secure(self, server_round: int, survivors: list[ClientUpdate], weights: dict[str, float],
                         sums: dict[str, np.ndarray], round_s: float, rejected: list[Rejection]) -> Aggregate | None:
        """A secure round's result: ``sums`` = sum over ``survivors`` of a_c (w_c - w) (their ``weights``, as
        sent) -> the survivors' weighted average (``apply_weighted_sum``), recorded as ``aggregate``
        records a plain round (no update norms: the server never sees one update)."""
        record = self._round_head(server_round, survivors, rejected)
        if record is None:
            return None
        ups = sorted(survivors, key=lambda u: (u.index, u.name))
        a = np.array([weights[u.name] for u in ups])
        arrays = apply_weighted_sum(self.state.arrays, sums, float(a.sum()), fixed=self.frozen_arrays())
        agg = self._server_step(server_round, Aggregate(arrays, a / a.sum(), tuple(u.name for u in ups), ()))
        self._record_aggregate(server_round, ups, agg, round_s, record)
        return agg

    def _server_step(self, server_round: int, agg: Aggregate) -> Aggregate:
        """The aggregate after the server's own step (``server_step``: server-lr, server-momentum); the new
        velocity is kept for ``after_round``'s checkpoint (empty with plain averaging)."""
        c = self.fed
        arrays, vel = server_step(self.state.arrays, agg.arrays, self.state.velocity, lr=c.server_lr,
                                  momentum=c.server_momentum, frozen=self.frozen_arrays())
        self._velocity[server_round] = vel
        return replace(agg, arrays=arrays)

    def _record_aggregate(self, server_round: int, valid: list[ClientUpdate], agg: Aggregate, round_s: float,
                          record: dict[str, Any]) -> None:
        """The figures of an aggregated round (its clients' weights, windows, loss, times) into its pending row."""
        c = self.fed
        ups = sorted(valid, key=lambda u: (u.index, u.name))
        w = agg.weights

        def wmean(key: str) -> float | None:
            vals = [u.metrics.get(key) for u in ups]
            return float(np.dot(w, np.asarray(vals, float))) if all(v is not None for v in vals) else None

        busy = union_seconds([(u.metrics["t-start"], u.metrics["t-end"]) for u in ups])
        train_busy = union_seconds([(u.metrics["t-train"], u.metrics["t-end"]) for u in ups])
        self._pending[server_round] = record | {
            "skipped": 0, "update_norms": [float(x) for x in agg.update_norms], "dp_noise_std": c.dp_noise * c.dp_clip,
            "clients": [u.name for u in ups], "weights": [float(x) for x in w],
            "windows": [int(u.windows) for u in ups], "train_loss": wmean("train-loss"),
            "val_mean_mae": wmean("val-mean-mae"),
            "client_train_s": float(sum(u.metrics["train-seconds"] for u in ups)), "client_busy_s": busy,
            "client_train_busy_s": train_busy, "round_s": round_s, "overhead_s": round_s - busy,
            "overhead_fraction": (round_s - busy) / round_s if round_s > 0 else None,
            "overhead_train_fraction": (round_s - train_busy) / round_s if round_s > 0 else None,
            "segments": [int(u.metrics.get("segments-used", 0)) for u in ups] if c.online else None,
        }

    def round_record(self, server_round: int) -> dict[str, Any]:
        """The figures ``aggregate`` kept of ``server_round`` (rejections, clients, weights, loss; a skipped
        round's too), until ``after_round`` writes them into the round's row."""
        return self._pending[server_round]

    def max_weight(self) -> float:
        """The weight cap as a multiple of the equal share (0: none): ``strategies.weight_cap``."""
        return weight_cap(self.fed.strategy, self.fed.max_weight)

    def _save_replies(self, server_round: int, ups: list[ClientUpdate], agg: Aggregate) -> None:
        d = self.out / "replies"
        d.mkdir(parents=True, exist_ok=True)
        payload: dict[str, Any] = {f"client{i}/{k}": v for i, u in enumerate(ups) for k, v in u.arrays.items()}
        payload |= {f"global/{k}": v for k, v in agg.arrays.items()}
        np.savez(d / f"round_{server_round:04d}.npz", names=np.array([u.name for u in ups]),
                 index=np.array([u.index for u in ups]), windows=np.array([u.windows for u in ups]),
                 cubes=np.stack([u.cube for u in ups]), weights=agg.weights, **payload)

    def test_windows(self) -> WindowSet:
        """The replicated test set's windows (stride 1), prepared with the prior (for both kinds)."""
        if self._test is None:
            files = self.test_files()
            if not files:
                raise ConfigError("no test files: give test-files (deployment) or a pool's data folder")
            prior = self.model.reference_prior(self.arm)
            self._test = file_windows(files, self.arm, self.cfg.data, prior)
            self._prior = prior_report(self._test, self.arm.short_joint_names) | {"name": prior.name}
        return self._test

    def test_files(self) -> list[str]:
        """The replicated test set: ``test-files``, else the pool's."""
        return list(self.fed.test_files) or ([str(p) for p in self.pool.test_files] if self.pool is not None else [])

    def evaluate_global(self) -> dict[str, Any]:
        """The global model's figures on the run's test files."""
        return evaluate(self.model, self.test_windows(), self.arm.short_joint_names)

    def after_round(self, server_round: int, arrays: dict[str, np.ndarray]) -> dict[str, Any]:
        """Evaluate when due, checkpoint the server state, rewrite the CSV, print one line."""
        t0 = time.perf_counter()
        self._load(arrays)
        row = self._pending.pop(server_round, {"round": server_round})
        if server_round % self.fed.eval_every == 0 or server_round == self.fed.rounds:
            row["test_mean_mae"] = float(self.evaluate_global()["mean_mae"])
        control, clients = self._controls.pop(server_round, (self.state.control, self.state.client_controls))
        self.state = ServerState(server_round, {k: np.array(v) for k, v in arrays.items()}, self.fp,
                                 [*self.state.rows, row], self._velocity.pop(server_round, self.state.velocity),
                                 control, clients)
        save_state(self.out, self.state)
        row["server_s"] = time.perf_counter() - t0
        write_metrics_csv(self.out / METRICS_FILE, self.state.rows)
        self.tracked.log_round(row)
        self._progress(row)
        return row

    def _progress(self, row: dict[str, Any]) -> None:
        parts = [f"round {row['round']}/{self.fed.rounds}",
                 f"clients {','.join(short_name(c) for c in row.get('clients', []))}",
                 "weights " + ",".join(f"{x:.3f}" for x in row.get("weights", []))]
        if row.get("train_loss") is not None:
            parts.append(f"loss {row['train_loss']:.4g}")
        if row.get("round_s") is not None:
            parts.append(f"{row['round_s']:.2f} s (clients busy {row['client_busy_s']:.2f} s, "
                         f"training {row['client_train_busy_s']:.2f} s)")
        if row.get("rejected"):
            parts.append(f"rejected {','.join(row['rejected'])}")
        if row.get("skipped"):
            parts.append("SKIPPED")
        if row.get("global_val_mae") is not None:
            parts.append(f"val MAE {row['global_val_mae']:.4f} N m")
        if row.get("test_mean_mae") is not None:
            parts.append(f"test MAE {row['test_mean_mae']:.4f} N m")
        self.say("  ".join(parts))

    def rejected_counts(self) -> dict[str, int]:
        """Rejected replies per kind over all rounds so far."""
        out: dict[str, int] = {}
        for r in self.state.rows:
            for item in r.get("rejected_kinds") or []:
                k, n = item.split("=")
                out[k] = out.get(k, 0) + int(n)
        return out

    def finish(self) -> dict[str, Any]:
        """Save the final global model (RUN/model) and RUN/summary.json; returns the summary."""
        report = self.evaluate_global()
        rows = self.state.rows
        done = rows[self.resumed_at:]
        if done and all(r.get("skipped") for r in done):
            raise FederatedRunError(f"no round of the run could be aggregated: round(s) "
                                    f"{', '.join(str(r['round']) for r in done)} each had fewer than "
                                    f"min-replies {self.min_replies()} valid replies (metrics.csv): "
                                    + "; ".join(dict.fromkeys(x for r in done for x in r.get("rejections", []))))
        fracs = [r["overhead_fraction"] for r in done if r.get("overhead_fraction") is not None]
        tfracs = [r["overhead_train_fraction"] for r in done if r.get("overhead_train_fraction") is not None]
        ok = [r for r in done if not r.get("skipped")]
        summary = {
            "rounds": self.state.round, "strategy": self.fed.strategy, "model": self.cfg.model.kind,
            "prior": self.model.reference_prior(self.arm).name, "pool": self.fed.pool,
            "test": report, "prior_test": self._prior, "startup_s": self.startup_s,
            "median_overhead_fraction": statistics.median(fracs) if fracs else None,
            "median_overhead_train_fraction": statistics.median(tfracs) if tfracs else None,
            "median_round_s": statistics.median(r["round_s"] for r in ok) if fracs else None,
            "median_client_busy_s": statistics.median(r["client_busy_s"] for r in ok) if fracs else None,
            "median_client_train_busy_s": statistics.median(r["client_train_busy_s"] for r in ok) if fracs else None,
            "resumed_at": self.resumed_at or None, "total_s": time.time() - self.started,
            "rejected": self.rejected_counts(), "skipped_rounds": [r["round"] for r in rows if r.get("skipped")],
            "optimizer_state": self.fed.optimizer_state,
            "regime": regime(rows, int(self.cfg.train.epochs), int(self.cfg.train.batch_size),
                             len(self.names) or self.expected_clients()),
            "learning_curve": learning_curve(rows),
        }
        if self.fed.dp_noise > 0:
            from ifl_hybrid.federated.privacy import privacy_spent

            summary["privacy"] = privacy_spent([r for r in rows if not r.get("skipped")], self.fed.dp_noise,
                                               len(self.names) or self.expected_clients())
            eps = {k: summary["privacy"][k]["epsilon"] for k in ("against_server", "released_model")}
            self.say(f"privacy: epsilon {eps['against_server']:.3g} against the server, {eps['released_model']:.3g} "
                     f"for the released model, at delta {summary['privacy']['delta']:g} (summary.json: the models)")
            self.tracked.log_metrics({f"epsilon_{k}": v for k, v in eps.items()}, step=self.state.round)
        save_checkpoint(self.out / "model", self.model, config=self.cfg, metrics={"federated": summary},
                        inputs={"test_files": [str(p) for p in self.test_files()], "pool": self.fed.pool,
                                "data_dir": self.fed.data_dir})
        write_json_atomic(self.out / "summary.json", summary)
        plot_learning_curves(self.out / LEARNING_CURVE_FILE, {self.fed.strategy: [summary["learning_curve"]]},
                             f"{self.fed.out}: {self.fed.strategy}, {self.cfg.model.kind}, pool {self.fed.pool}")
        self.tracked.log_metrics(report_metrics(report, "test") | report_metrics(self._prior or {}, "test_prior"),
                                 step=self.state.round)
        return summary

    def log_outputs(self) -> None:
        """The run folder as the MLflow run's artifacts: the final model (``model/``), config.json,
        metrics.csv, summary.json, prior_fit.json and every plot (``RUN/*.png``)."""
        files = ["config.json", METRICS_FILE, "summary.json", PRIOR_FIT_FILE]
        self.tracked.log_artifacts([self.out / f for f in files])
        self.tracked.log_artifacts(sorted(self.out.glob("*.png")), under="plots")
        self.tracked.log_artifacts([self.out / "model"], under="model")
