def test_whole_command_throughput_cpu_and_stages(run_script):
    out = run_script("bench_sequence.py", "--frames", "2", "--runs", "1", "--keyframes", "2")
    text = out.stdout
    assert text.startswith("plan-from-image on a 960×540 video, 2 frames, --planner grid\n")
    assert (
        "| runs | wall [s] (median) | frames/s | start-up [s] | solved | target ≥ 8 frames/s |"
        in text
    )
    assert any(line.startswith("| 1 | ") and "| 2/2 |" in line for line in text.splitlines())
    assert "| CPU [s] | start-up CPU [s] (1-frame clip) | CPU per further frame [ms] |" in text
    assert "| read | perception | projection | goal | planning | write | total |" in text
