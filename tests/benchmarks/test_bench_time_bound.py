def test_overrun_per_space_and_radius(run_script):
    out = run_script(
        "bench_time_bound.py",
        *("--maps", "1", "--budgets", "0.02", "--radii", "1", "--planners", "rrtconnect"),
    ).stdout
    assert out.startswith("budgets [0.02] s, 1 synthetic maps; overrun = wall time of plan()")
    assert (
        "| space | turning radius [m] | runs | median overrun [s] | max overrun [s] | planner |"
        in out
    )
    rows = [r.split("|") for r in out.splitlines() if r.startswith("| ") and "rrtconnect" in r]
    assert [(r[1].strip(), r[2].strip(), r[3].strip()) for r in rows] == [
        ("r2", "–", "1"),
        ("se2", "–", "1"),
        ("dubins", "1", "1"),
        ("reeds_shepp", "1", "1"),
    ]
