"""The extra CPU time of one secure sum (SecAgg+: Flower's client mod, our server stages, the limb codec)
against the plain sum of the same arrays, for 4, 8 and 18 clients, all in this process (no network: the
protocol's computation only; a deployment adds its four message exchanges instead of one).

Each client sends ``--values`` float64 values (default 40,000: about a 64-unit hybrid's weights, or the
identification statistics of a 7-joint arm); the plain reference is the float64 sum of the same arrays
(what the server does without secure aggregation). Repeated ``--repeat`` times, the median printed, with
the ratio secure / plain, the seconds per client, and the check that the secure sum is the exact sum.

    PYTHONPATH=$PWD python benchmarks/bench_secure_aggregation.py [--values 40000] [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from flwr.app import Context, Message, RecordDict
from flwr.client.mod import secaggplus_mod
from flwr.supercore.task_identity import TaskIdentity

from ifl_hybrid.federated.secure_aggregation import in_process_send, protocol_sizes, secure_reply, secure_sum


def one(clients: int, values: int, seed: int) -> tuple[float, float, float]:
    """(secure s, plain s, largest |secure - plain|) for one sum."""
    rng = np.random.default_rng(seed)
    data = {n: {"x": rng.normal(size=values) * 100.0} for n in range(1, clients + 1)}
    ctx = {n: Context(run_id=1, node_id=n, node_config={}, state=RecordDict(), run_config={}) for n in data}

    def app_of(node: int):
        def app(msg: Message, ctxt: Context) -> Message:
            return Message(secure_reply(data[node], clients), reply_to=msg)

        return lambda m: secaggplus_mod(m, ctx[node], app)

    apps = {n: app_of(n) for n in data}
    t0 = time.perf_counter()
    sums, _ = secure_sum(in_process_send(apps), {n: RecordDict() for n in data})
    secure = time.perf_counter() - t0
    t0 = time.perf_counter()
    plain = np.sum([d["x"] for d in data.values()], axis=0)
    plain_s = time.perf_counter() - t0
    return secure, plain_s, float(np.max(np.abs(sums["x"] - plain)))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--values", type=int, default=40_000)
    p.add_argument("--repeat", type=int, default=3)
    a = p.parse_args()
    TaskIdentity.task_id, TaskIdentity.run_id, TaskIdentity.node_id = 1, 1, 0  # as a ServerApp sets it
    print(f"{a.values} float64 values per client, median of {a.repeat}, in one process")
    print("| clients | shares, threshold | secure sum (s) | plain sum (s) | extra per round (s) | per client (s) | "
          "max abs error |")
    print("|---|---|---|---|---|---|---|")
    for clients in (4, 8, 18):
        runs = [one(clients, a.values, k) for k in range(a.repeat)]
        s = statistics.median(r[0] for r in runs)
        plain = statistics.median(r[1] for r in runs)
        err = max(r[2] for r in runs)
        shares, threshold = protocol_sizes(clients)
        print(f"| {clients} | {shares}, {threshold} | {s:.3f} | {plain:.5f} | {s - plain:.3f} | {s / clients:.3f} | "
              f"{err:.2e} |", flush=True)


if __name__ == "__main__":
    main()
