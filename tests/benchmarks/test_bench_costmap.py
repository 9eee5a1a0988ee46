def test_prints_one_row_per_grid(run_script):
    out = run_script("bench_costmap.py", "--repeats", "2").stdout
    assert out.startswith(
        "| grid | cells | build [ms] | project [ms] | costmap [ms] | 3 remaps [ms] "
        "| project / 3 remaps | fusion update [ms] | window() [ms] |\n|---|"
    )
    rows = [line for line in out.splitlines() if line.startswith("| ") and "known" in line]
    assert [r.split("|")[1].strip() for r in rows] == ["200×200 @ 0.1 m", "400×400 @ 0.05 m"]
