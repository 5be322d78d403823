"""Results do not depend on the BLAS thread count (docs/reliability.md, "Thread-count independence").

Two processes, one with ``OMP_NUM_THREADS=OPENBLAS_NUM_THREADS=1`` (what Ray sets in its
workers) and one with them unset, roll out ``cas`` and ``velocity_obstacle`` on the paper
scenarios, a sample of Imazu problems and 20 random scenarios (short rollouts that include
panel solves) and the long rollout that diverged before (``tests/thread_probe.py``), and must
give bit-identical fingerprints. The panel kernels are also checked on
their own at sizes past every OpenBLAS threading threshold, with 1 and 4 threads, both with
thread control and with the numpy fallbacks. The local
against Ray comparison with ``cas`` is in ``test_ray_cas_equals_local``.
"""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _env(threads: str | None) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARS}
    if threads is not None:
        env.update(dict.fromkeys(THREAD_VARS, threads))
    return env


def _run_pair(args: list[str], settings: tuple[str | None, str | None]) -> list[str]:
    procs = [
        subprocess.Popen(args, cwd=REPO, env=_env(t), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for t in settings
    ]
    outs = []
    for p in procs:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        outs.append(out)
    return outs


def test_rollouts_identical_with_one_thread_and_default() -> None:
    # "unset" is OpenBLAS's default, one thread per core; on a one-core machine ask for 4.
    other = None if (os.cpu_count() or 1) >= 2 else "4"
    one, default = _run_pair([sys.executable, "-m", "tests.thread_probe", "--steps", "30"], ("1", other))
    a, b = json.loads(one), json.loads(default)
    assert a["_panel_solves"] > 20  # the CAS re-planned: the panel solve ran in these rollouts
    differing = sorted(k for k in a if a[k] != b.get(k))
    assert not differing, f"fingerprints differ between 1 thread and the default: {differing}"
    assert len(a) == 2 * 27 + 2


KERNELS = textwrap.dedent(
    """
    import hashlib
    import numpy as np
    from marine_cas_env.cas import dense
    rng = np.random.default_rng(5)
    n = 400  # past the LU threshold (n^2 >= 10000) and, with 6000 points, every gemv/gemm one
    a = rng.normal(size=(n, n)) / (2 * np.pi)
    np.fill_diagonal(a, 0.5)
    b = rng.normal(size=(n, 3))
    p = rng.normal(size=(6000, n))
    q = rng.normal(size=(n, 2))
    def kernels():
        return (dense.solve(a, b), dense.matvec(p, b[:, 0]), dense.mat_n2(p, q), dense.matmul(p, q),
                dense.outer2(q, q), dense.dot2(q, b[0, :2]))
    threads = [lib.get_num_threads() for lib in dense._blas_controllers()]
    controlled = kernels()
    assert [lib.get_num_threads() for lib in dense._blas_controllers()] == threads  # restored
    assert np.allclose(controlled[0], np.linalg.solve(a, b)) and np.allclose(controlled[2], p @ q)
    dense._BLAS = []  # no thread control: the numpy fallbacks
    fallback = kernels()
    assert np.allclose(fallback[0], controlled[0], atol=1e-9) and np.allclose(fallback[1], controlled[1])
    h = hashlib.sha256()
    for x in (*controlled, *fallback, dense.eliminate(a, b)):
        h.update(np.ascontiguousarray(x).tobytes())
    print(h.hexdigest())
    """
)


def test_dense_kernels_identical_with_1_and_4_threads() -> None:
    one, four = _run_pair([sys.executable, "-c", KERNELS], ("1", "4"))
    assert one == four


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")
def test_ray_cas_equals_local(tmp_path: Path) -> None:
    """``cas`` on paper_fig1 and paper_fig6: Ray workers (OMP_NUM_THREADS=1) give the local records."""
    import ray

    from tests.helpers import assert_same
    from training.evaluate import deterministic_part, evaluate, read_episodes

    local = evaluate("paper", "cas", tmp_path / "local", episodes=2, progress=False)
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
    try:
        evaluate("paper", "cas", tmp_path / "ray", episodes=2, backend="ray", workers=2, progress=False)
    finally:
        ray.shutdown()
    got = {r["episode_id"]: deterministic_part(r) for r in read_episodes(tmp_path / "ray" / "episodes.jsonl")}
    want = {r["episode_id"]: deterministic_part(r) for r in local.records}
    assert_same(got, want)
