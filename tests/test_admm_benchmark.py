"""Smoke run of benchmarks/admm_scaling.py, so that it cannot rot (no timing asserts)."""


def test_admm_scaling_smoke(load_benchmark, capsys):
    load_benchmark("admm_scaling").main(["--buildings", "12", "--workers", "0", "--slow-steps", "1",
                                         "--block-size", "6", "--max-iterations", "40"])
    out = capsys.readouterr().out
    assert "central joint QP" in out and "ratio ADMM / central per window" in out
    assert "cold window: converged" in out and "next window (warm)" in out and "objective gap" in out
