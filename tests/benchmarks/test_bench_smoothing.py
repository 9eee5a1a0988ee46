def test_paired_smoothing_table_per_planner(run_script, folder_dataset):
    out = run_script(
        "bench_smoothing.py",
        *("--dataset", "folder", "--root", folder_dataset, "--split", "val"),
        *("--planners", "grid,rrtstar", "--time-limit", "0.05", "--episodes", "2"),
    ).stdout
    assert out.startswith("# folder val, oracle, 2 episodes, seed 0, budget 0.05 s\n")
    assert "| planner | paths | regret raw | regret smoothed | turning raw [rad/m] " in out
    rows = {r.split("|")[1].strip(): r for r in out.splitlines() if r.startswith("| ")}
    assert set(rows) == {"planner", "grid", "rrtstar"}
    assert rows["grid"].startswith("| grid | 2 | 1.000 | ")  # the optimum's own regret is 1
    assert rows["grid"].split("|")[10].strip() == "0"  # smoothing never raises J
