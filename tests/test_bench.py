"""scripts/bench.py --quick runs and writes every figure it promises (values are not asserted:
speed is measured in benchmarks, never in tests)."""

import json

import pytest


@pytest.mark.slow
def test_quick_bench_writes_its_figures(run_script, tmp_path):
    rc, out, err = run_script("bench.py", "--quick", "--out", "b")
    assert rc == 0, err
    doc = json.loads((tmp_path / "b/bench.json").read_text())
    for key in ("mujoco_ratio_1worker", "mujoco_speedup_2workers", "discrete_vs_dlsim_speedup",
                "tune_ratio", "peak_memory_mb", "raw_mj_step_us", "growth", "machine",
                "raw_mj_step_speedup_2workers", "mujoco_2worker_speedup_vs_raw",
                "global_vs_mpso_discrete", "global_vs_mpso_mujoco", "schur_speedup_d10",
                "schur_speedup_d50", "friction_mujoco_ratio", "friction_exact_ratio",
                "friction_constraint_ratio", "friction_mujoco_itae_error",
                "friction_constraint_itae_error"):
        assert key in doc
    assert all(doc[k] > 0 for k in ("mujoco_ratio_1worker", "mujoco_speedup_2workers",
                                    "discrete_vs_dlsim_speedup", "tune_ratio", "peak_memory_mb",
                                    "raw_mj_step_speedup_2workers", "global_vs_mpso_discrete",
                                    "global_vs_mpso_mujoco", "friction_mujoco_ratio",
                                    "friction_exact_ratio", "friction_constraint_ratio"))
    assert {g["vary"] for g in doc["growth"]} == {"population", "horizon_s", "delay_s"}
    assert (tmp_path / "b/bench.png").read_bytes()[:4] == b"\x89PNG"
    assert "x raw" in out and "x m-PSO" in out and "x the frictionless run" in out
