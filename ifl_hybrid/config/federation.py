"""The ``[federation]`` table: how a federated run is organised (pool, strategy, rounds, sampling,
robustness, and the run's own settings). Pure data and its checks; no Flower, no torch."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields
from typing import Any

from ifl_hybrid.errors import ConfigError
from ifl_hybrid.settings import setting

DEFAULT_MIN_VOLUME = 1e-6
"""m^3 (1 cm^3): 60 times below the flattest honest cube of the simulated datasets (a square or circle
in a plane, about 0.2 x 0.2 x 0.0015 m = 6e-5 m^3); training trajectories span volumes of 1e-3 m^3 and more."""

STRATEGIES = ("fedavg", "fedprox", "fedcube", "fedcubenq")
"""The aggregation strategies (federated/strategies.py)."""
CUBE_STRATEGIES = ("fedcube", "fedcubenq")
ROBUST = ("none", "trimmed-mean", "median")
"""Robust aggregations (federated/strategies.py)."""
POOL_NAMES = ("all", "o70", "n70", "scal4", "scal6", "scal9", "right", "task-square", "task-spot", "files",
              "robots")
"""The built-in pools (federated/pools.py)."""


def check_strategy(name: str) -> str:
    """The strategy name, lower case; ConfigError naming the known ones otherwise."""
    key = str(name).lower()
    if key not in STRATEGIES:
        raise ConfigError(f"unknown strategy {name!r}; strategies: {', '.join(STRATEGIES)}")
    return key


def check_robust(name: str) -> str:
    """The robust-aggregation name; ConfigError naming the known ones otherwise."""
    key = str(name).lower()
    if key not in ROBUST:
        raise ConfigError(f"unknown robust {name!r}; robust: {', '.join(ROBUST)}")
    return key


FAULT_KINDS = ("crash", "error", "delay", "nan", "shape", "names", "dtype", "scale", "noise", "windows",
               "forged-cube")
DROPOUT_FAULTS = ("crash", "error", "delay")
"""Faults that lose a client's reply (the others forge one)."""
SECURE_MIN_CLIENTS = 3
"""Secure aggregation needs at least this many clients in a sum: with two, each learns the other's from it."""
_DEFAULTS = {"delay": "60", "scale": "-5", "noise": "1", "windows": "1000000000",
             "forged-cube": "3;0;0;0.02"}


@dataclass(frozen=True)
class Fault:
    """One injected fault: ``client`` (name or index, as written), ``round`` (None: every round), kind, value."""

    client: str
    round: int | None
    kind: str
    value: str = ""

    def spec(self) -> str:
        """The fault as written: ``KIND`` or ``KIND=VALUE``."""
        return f"{self.kind}={self.value}" if self.value else self.kind

    def matches(self, name: str, index: int, server_round: int) -> bool:
        """Whether the fault hits client ``name`` (or ``index``) in round ``server_round`` (any if it names none)."""
        return self.client in (name, str(index)) and self.round in (None, server_round)


def parse_faults(text: str) -> tuple[Fault, ...]:
    """The faults of a ``faults`` setting; ConfigError naming the key and the bad item."""
    out = []
    for item in (s.strip() for s in str(text or "").split(",")):
        if not item:
            continue
        parts = item.split(":")
        if len(parts) != 3 or not parts[0]:
            raise ConfigError(f"faults: {item!r} is not CLIENT:ROUND:KIND[=VALUE]")
        client, rnd, kind = parts
        kind, _, value = kind.partition("=")
        if kind not in FAULT_KINDS:
            raise ConfigError(f"faults: unknown kind {kind!r} in {item!r}; kinds: {', '.join(FAULT_KINDS)}")
        if rnd != "*" and not (rnd.isdigit() and int(rnd) >= 1):
            raise ConfigError(f"faults: round must be a number >= 1 or '*', got {rnd!r} in {item!r}")
        value = value or _DEFAULTS.get(kind, "")
        try:
            nums = [float(v) for v in value.split(";")] if value else []
        except ValueError as exc:
            raise ConfigError(f"faults: value {value!r} of {item!r} is not a number") from exc
        if kind == "forged-cube" and (len(nums) != 4 or nums[3] <= 0):
            raise ConfigError(f"faults: forged-cube takes X;Y;Z;E (E > 0), got {value!r}")
        if kind in ("delay", "noise", "windows") and nums[0] < 0:
            raise ConfigError(f"faults: {kind} must be >= 0, got {value!r}")
        out.append(Fault(client, None if rnd == "*" else int(rnd), kind, value))
    return tuple(out)



CLIENT_TRAINERS = ("sequential", "batched")
"""How a simulation trains a round's clients: each in its own node (a Ray actor), or all in the server's
process as one batched model (``training_batched``; the way to use a GPU: ``train.device = "cuda"``)."""
DRIFT_CORRECTIONS = ("none", "scaffold")
"""Client-drift correction: none, or SCAFFOLD's control variates (Karimireddy et al. 2020; strategies.py)."""
OPTIMIZER_STATES = ("fresh", "persistent")
"""Client optimizer across rounds: a new Adam each round, or each client's Adam kept (its moments, step count)."""
RUN_SETTINGS = ("rounds", "eval_every", "val_every", "ray_address", "out", "client_cpus", "ray_cpus", "round_timeout",
                "poll_interval", "save_replies", "verbose")
"""Federation keys that do not change the weights a round produces: they may differ on ``--resume``."""


@dataclass(frozen=True)
class FederationConfig:
    """A federated run's organisation. Units: round_timeout and poll_interval in s, cube_min_volume in m^3.

    Checked when it is made (the constructor, ``dataclasses.replace``, ``from_dict``): an invalid table
    is a ConfigError naming its key (``federation.rounds must be ...``), never an object. The run folder
    ``out`` may still be empty (a flag gives it later); ``setup.validate`` asks for it, and checks the pool
    and the files, before a run starts.
    """

    data_dir: str = setting("", flag="--data", help="dataset folder the pool is built from (\"\" in a deployment: "
                            "each robot's node config names its own)")
    pool: str = setting("all", flag="--pool", choices=POOL_NAMES, help="the client pool (federated/pools.py)")
    strategy: str = setting("fedavg", flag="--strategy", choices=STRATEGIES, help="the aggregation strategy")
    rounds: int = setting(10, flag="--rounds", help="federated rounds")
    clients_per_round: int = setting(4, flag="--clients-per-round", help="clients sampled per round")
    mu: float = setting(0.25, flag="--mu", help="FedProx proximal weight, >= 0 (fedprox only; the paper's best 0.25)")
    out: str = setting("", flag="--out", help="run folder RUN")
    eval_every: int = setting(10, flag="--eval-every", help="evaluate the global model on the test set every N "
                              "rounds (and after the last)")
    cube_low: float = setting(0.1, help="lower end of FedCube's cube-weight range (the paper's and the published "
                              "code's 0.1; --cube-range sets both ends)")
    cube_high: float = setting(1.0, help="upper end of the cube-weight range (paper 1; the published code's "
                               "0.1 + 1/9)")
    online: bool = setting(False, flag="--online", help="online learning: data grow by one segment per selection")
    online_segments: int = setting(475, flag="--online-segments", help="K sequential segments per client (online)")
    validate: bool = setting(True, negative="--no-validate", help="each client reports its validation-block MAE "
                             "after training")
    val_every: int = setting(0, flag="--val-every", help="the global model's MAE on every client's validation "
                             "block every N rounds (metrics.csv global_val_mae; 0: at the test evaluations)")
    server_lr: float = setting(1.0, flag="--server-lr", help="the server's step on the round's averaged update "
                               "d = w_avg - w: w + server-lr x v, v = server-momentum x v + d (1 with momentum 0: "
                               "plain averaging; FedAvgM, docs/federated.md)")
    server_momentum: float = setting(0.0, flag="--server-momentum", help="the server's momentum on the averaged "
                                     "updates, in [0, 1) (0: none; FedAvgM's 0.9)")
    drift_correction: str = setting("none", flag="--drift-correction", choices=DRIFT_CORRECTIONS,
                                    help="scaffold: each client's gradient corrected by c - c_i (the round's "
                                    "weighted mean gradient less its own, from the last round it trained), so "
                                    "clients with other motions stop pulling apart; each sends its mean gradient "
                                    "beside its weights (docs/federated.md)")
    optimizer_state: str = setting("fresh", flag="--optimizer-state", choices=OPTIMIZER_STATES,
                                   help="fresh: a new Adam every round; persistent: each client keeps its Adam "
                                   "between the rounds it is sampled (Flower's context.state)")
    client_trainer: str = setting("sequential", flag="--client-trainer", choices=CLIENT_TRAINERS,
                                  help="sequential: each client on its own node; batched (simulation): the server "
                                  "process trains a round's clients as one batched model (with --device cuda: on "
                                  "the GPU)")
    client_cpus: float = setting(2.0, flag="--client-cpus", help="Ray CPUs per client, capped at ray-cpus (on 2 "
                                 "cores 2: one client at a time; 1: two at a time)")
    ray_cpus: int = setting(0, flag="--ray-cpus", help="CPUs Ray may use (0: all)")
    ray_address: str = setting("", flag="--ray-address", help="run the clients on this running Ray cluster "
                               "(HOST:PORT of `ray start --head`; \"\": start Ray here)")
    round_timeout: float = setting(3600.0, flag="--round-timeout", help="s a round waits for its replies (a "
                                   "missing one is a timeout rejection)")
    poll_interval: float = setting(0.01, help="simulation: s between the server's polls for replies (Flower: 0.1)")
    test_files: tuple[str, ...] = setting((), flag="--test-files", many=True,
                                          help="test files (none: the pool's test set)")
    expected_clients: int = setting(0, flag="--expected-clients", help="deployment: SuperNodes to wait for (0: "
                                    "the pool's size)")
    save_replies: bool = setting(False, flag="--save-replies", help="keep each round's client arrays in "
                                 "RUN/replies (tests)")
    verbose: bool = setting(False, flag="--verbose", help="show Flower's and Ray's own logs")
    # faults and adversaries (docs/robustness.md)
    min_replies: int = setting(0, flag="--min-replies", help="valid replies a round needs, else it is skipped and "
                               "the global model kept (0: half the clients per round, rounded up)")
    max_update_norm: float = setting(0.0, flag="--max-update-norm", help="reject a reply whose update "
                                     "||w - w_global||_2 exceeds it (0: no bound)")
    cube_checks: bool = setting(True, negative="--no-cube-checks", help="cube strategies: reject cubes below "
                                "cube-min-volume or outside the arm's reach")
    cube_min_volume: float = setting(DEFAULT_MIN_VOLUME, flag="--cube-min-volume", help="smallest accepted cube, "
                                     "m^3")
    max_weight: float = setting(-1.0, flag="--max-weight", help="cap on a client's aggregation weight, times the "
                                "equal share (0: none; -1: 2 for fedcube and fedcubenq, none otherwise)")
    robust: str = setting("none", flag="--robust", choices=ROBUST, help="coordinate-wise robust aggregation with "
                          "the strategy's weights")
    trim: float = setting(0.25, flag="--trim", help="trimmed-mean: fraction cut at each end")
    dp_clip: float = setting(0.0, flag="--dp-clip", help="differential privacy: each client clips its update to "
                             "this L2 norm (0: off)")
    dp_noise: float = setting(0.0, flag="--dp-noise", help="differential privacy: noise multiplier z, each client "
                              "adds Gaussian noise of std z x dp-clip to its update (summary.json: the epsilon)")
    secure_aggregation: bool = setting(False, flag="--secure-aggregation", help="the server sees sums only, under "
                                       "SecAgg+: round 0's statistics over groups of >= 3 clients (also the folds of "
                                       "the ridge by CV and the guard) and every round's weighted update (>= 3 "
                                       "clients a round, no robust aggregation; docs/privacy.md)")
    secure_min_weight: float = setting(0.1, flag="--secure-min-weight", help="secure aggregation: a robot refuses "
                                       "a weight below this fraction of the equal share 1/C, or above the weight cap")
    faults: str = setting("", flag="--faults", help="inject faults: CLIENT:ROUND:KIND[=VALUE],... (kinds: crash "
                          "error delay nan shape names dtype scale noise windows forged-cube; ROUND * = every round; "
                          "federated/faults.py)")

    def __post_init__(self) -> None:
        tf = self.test_files
        tf = tuple(v for v in (tf.split(",") if isinstance(tf, str) else tf) if v)
        object.__setattr__(self, "test_files", tf)
        self._check()

    def to_dict(self) -> dict[str, Any]:
        """The table as a plain dict (``test_files`` as a list)."""
        d = asdict(self)
        d["test_files"] = list(self.test_files)
        return d

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FederationConfig:
        """The table from a mapping (ConfigError naming an unknown key)."""
        from ifl_hybrid.data.windows import checked_keys

        return cls(**checked_keys(cls, d, "federation"))

    def _check(self) -> None:
        """Range checks of every key (the pool's folder and the files are checked by ``setup.validate``)."""
        for key, named in (("strategy", check_strategy), ("robust", check_robust)):
            try:
                named(getattr(self, key))
            except ConfigError as exc:
                raise ConfigError(f"federation.{key}: {exc}") from None
        if self.strategy != self.strategy.lower():
            raise ConfigError(f"federation.strategy must be lower case, got {self.strategy!r}")
        if self.pool not in POOL_NAMES:
            raise ConfigError(f"federation.pool: unknown pool {self.pool!r}; pools: {', '.join(POOL_NAMES)}")
        if self.optimizer_state not in OPTIMIZER_STATES:
            raise ConfigError(f"federation.optimizer-state must be one of {', '.join(OPTIMIZER_STATES)}, "
                              f"got {self.optimizer_state!r}")
        if self.client_trainer not in CLIENT_TRAINERS:
            raise ConfigError(f"federation.client-trainer must be one of {', '.join(CLIENT_TRAINERS)}, "
                              f"got {self.client_trainer!r}")
        if self.client_trainer == "batched" and not self.data_dir:
            raise ConfigError("federation.client-trainer = batched runs a simulation's clients in the server's "
                              "process: it needs data-dir (a pool), not a deployment")
        if not isinstance(self.secure_aggregation, bool):
            raise ConfigError(f"federation.secure-aggregation must be true or false, got {self.secure_aggregation!r}")
        if self.secure_aggregation:
            self._check_secure()
        if self.drift_correction not in DRIFT_CORRECTIONS:
            raise ConfigError(f"federation.drift-correction must be one of {', '.join(DRIFT_CORRECTIONS)}, "
                              f"got {self.drift_correction!r}")
        if self.client_trainer == "batched" and self.faults:
            raise ConfigError("federation.client-trainer = batched trains the clients in the server's process, "
                              "which does not inject faults: use client-trainer = sequential with faults")
        for name, low in (("rounds", 1), ("clients_per_round", 1), ("eval_every", 1), ("online_segments", 1),
                          ("val_every", 0),
                          ("ray_cpus", 0), ("expected_clients", 0), ("min_replies", 0)):
            _int(name, getattr(self, name), low)
        _number("mu", self.mu)
        if not 0 < self.cube_low <= self.cube_high:
            raise ConfigError(f"federation.cube-low, cube-high: the cube range must satisfy 0 < cube-low <= "
                              f"cube-high, got {self.cube_low}, {self.cube_high}")
        for name in ("client_cpus", "round_timeout", "poll_interval"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not v > 0:
                raise ConfigError(f"federation.{name.replace('_', '-')} must be > 0, got {v!r}")
        if self.min_replies > self.clients_per_round:
            raise ConfigError(f"federation.min-replies ({self.min_replies}) is larger than clients-per-round "
                              f"({self.clients_per_round})")
        for name in ("max_update_norm", "cube_min_volume", "dp_clip", "dp_noise"):
            _number(name, getattr(self, name))
        lr = self.server_lr
        if isinstance(lr, bool) or not isinstance(lr, int | float) or not (0 < lr < math.inf):
            raise ConfigError(f"federation.server-lr must be a finite number > 0, got {lr!r}")
        b = self.server_momentum
        if isinstance(b, bool) or not isinstance(b, int | float) or not 0 <= b < 1:
            raise ConfigError(f"federation.server-momentum must be in [0, 1), got {b!r}")
        m = self.max_weight
        if isinstance(m, bool) or not isinstance(m, int | float) or not (m in (-1, 0) or 1 <= m < math.inf):
            raise ConfigError(f"federation.max-weight must be -1 (default), 0 (no cap) or >= 1 (times the equal "
                              f"share), got {m!r}")
        if not (isinstance(self.trim, int | float) and 0 <= self.trim < 0.5):
            raise ConfigError(f"federation.trim must be in [0, 0.5), got {self.trim!r}")
        if self.dp_noise > 0 and self.dp_clip <= 0:
            raise ConfigError("federation.dp-noise needs dp-clip > 0 (the noise is calibrated to the clipping "
                              "norm)")
        if self.dp_noise > 0 and self.robust != "none":
            raise ConfigError(f"federation.dp-noise is calibrated for the weighted average; it cannot be used with "
                              f"robust {self.robust!r}")
        parse_faults(self.faults)
        if self.drift_correction == "scaffold":
            self._check_scaffold()

    def _check_scaffold(self) -> None:
        """What SCAFFOLD's control variates rule out: each client sends its mean gradient in clear, and the
        server averages them plainly."""
        head = "federation.drift-correction = scaffold"
        if self.secure_aggregation:
            raise ConfigError(f"{head}: under secure-aggregation the server sees sums only, but each client's mean "
                              "gradient (its control variate) would travel unmasked")
        if self.dp_clip > 0:
            raise ConfigError(f"{head}: with dp-clip the weights are clipped and noised, but the mean gradient would "
                              "leave the robot unclipped and un-noised")
        if self.robust != "none":
            raise ConfigError(f"{head} averages the control variates plainly; with "
                              f"robust {self.robust!r} one forged gradient would still steer every client")
        if self.strategy == "fedprox":
            raise ConfigError(f"{head} corrects the drift FedProx's proximal term "
                              "damps: use fedavg (or a cube strategy) with it, not fedprox")

    def _check_secure(self) -> None:
        """What secure aggregation rules out: the server sees only the round's sum, never one reply."""
        if self.robust != "none":
            raise ConfigError(f"federation.secure-aggregation sums the updates under masks: the server cannot take "
                              f"a coordinate-wise {self.robust} of replies it never sees (use robust = none)")
        if self.client_trainer == "batched":
            raise ConfigError("federation.secure-aggregation: client-trainer = batched trains the clients in the "
                              "server's process, which would see every update (use sequential)")
        if self.save_replies:
            raise ConfigError("federation.secure-aggregation: save-replies would need the clients' updates, which "
                              "the server never sees")
        if not isinstance(self.clients_per_round, bool) and isinstance(self.clients_per_round, int) and \
                self.clients_per_round < SECURE_MIN_CLIENTS:
            raise ConfigError(f"federation.secure-aggregation needs clients-per-round >= {SECURE_MIN_CLIENTS} (with "
                              f"fewer, a client learns the others' updates from the sum), got {self.clients_per_round}")
        m = self.secure_min_weight
        if isinstance(m, bool) or not isinstance(m, int | float) or not 0 <= m <= 1:
            raise ConfigError(f"federation.secure-min-weight must be in [0, 1] (a fraction of the equal share), "
                              f"got {m!r}")
        poison = sorted({f.kind for f in parse_faults(self.faults)} - set(DROPOUT_FAULTS))
        if poison:
            raise ConfigError(f"federation.faults: under secure-aggregation only dropouts "
                              f"({', '.join(DROPOUT_FAULTS)}) can be injected; {', '.join(poison)} would forge a "
                              "reply the server never sees "
                              "(the robots' own checks refuse it, docs/privacy.md)")


def _int(name: str, v: Any, low: int) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or int(v) != v or v < low:
        raise ConfigError(f"federation.{name.replace('_', '-')} must be an integer >= {low}, got {v!r}")


def _number(name: str, v: Any) -> None:
    if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v < 0:
        raise ConfigError(f"federation.{name.replace('_', '-')} must be a number >= 0, got {v!r}")


FIELDS = tuple(f.name for f in fields(FederationConfig))
