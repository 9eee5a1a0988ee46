def test_quality_on_synthetic_and_camvid_maps(run_script, synthetic_data):
    # synthetic_data has camvid/val: its frames' ground truth makes the CamVid maps
    out = run_script(
        "bench_planning.py",
        *("--maps", "1", "--real", "2", "--budgets", "0.05", "--planners", "rrtstar"),
        *("--e2e", "0", "--data", synthetic_data),
    )
    assert "## Path cost against the grid optimum (3 maps, " in out.stdout
    assert (
        "| planner | budget [s] | maps | solved | J / J_grid median | p25–p75 | max |" in out.stdout
    )
    rows = [line for line in out.stdout.splitlines() if line.startswith("| rrtstar | 0.05 | ")]
    assert len(rows) == 1 and rows[0].startswith("| rrtstar | 0.05 | 3 | ")
    assert "# camvid:f000 rrtstar done" in out.stderr  # the first and last val frames
    assert "# camvid:f009 rrtstar done" in out.stderr
    assert "plan-from-image" not in out.stdout  # --e2e 0


def test_grid_optimum_and_stage_timings_without_data(run_script, tmp_path):
    out = run_script(
        "bench_planning.py",
        *("--maps", "1", "--real", "1", "--budgets", "0.05", "--planners", "grid"),
        *("--e2e", "1", "--data", tmp_path / "absent"),
    ).stdout
    assert "## Path cost against the grid optimum (1 maps, " in out  # no CamVid maps
    assert any(line.startswith("| grid | 0.05 | 1 | 1/1 | 1.000 |") for line in out.splitlines())
    assert "## plan-from-image stage timings [s]" in out
    assert "Frame `synthetic_road.png` (synthetic), bundled model;" in out
    assert "1 warm runs" in out
    header = next(line for line in out.splitlines() if line.startswith("| read |"))
    assert "| perception |" in header and "| planning |" in header and header.endswith("| wall |")
