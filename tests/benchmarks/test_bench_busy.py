def test_old_and_new_setups_idle_and_busy(run_script):
    args = ("--rounds", "1", "--calls", "1", "--warmup", "0", "--settle", "0")
    out = run_script("bench_busy.py", *args).stdout
    assert out.startswith("Segmenter.predict, bundled model, 360x480 frame; 1 rounds x 1 calls")
    assert "| setup | threads | OpenMP env | idle median ms | busy median ms | busy / idle |" in out
    setups = [r.split("|")[1].strip() for r in out.splitlines() if r.startswith("| ")]
    assert setups == ["setup", "old", "new"]
    assert "new idle / old idle = " in out and "new busy / new idle = " in out
