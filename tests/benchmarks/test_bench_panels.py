def test_panel_drawing_and_video_writers_are_timed(run_script):
    out = run_script("bench_panels.py", "--panels", "3", "--warmup", "1", "--command-runs", "0")
    text = out.stdout
    assert text.startswith("panels of a 960×540 frame: 1598×626 px, 3 per video\n")
    assert "| draw_plan (whole panel) |" in text and "| of it: axes and colour bar |" in text
    rows = [line for line in text.splitlines() if line.startswith(("| OpenCV", "| PyAV"))]
    assert [row.split(" | ")[1] for row in rows] == ["mp4v", "h264", "vp9"]
    assert rows[0].split(" | ")[4] == "1.00"  # the ratios are against mp4v
