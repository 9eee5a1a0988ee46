def test_times_one_pass_batched_and_sequential_samples(run_script):
    args = ("--samples", "2", "--repeats", "1", "--warmup", "0", "--threads", "1")
    out = run_script("bench_mc_dropout.py", *args).stdout
    assert out.startswith("# Segmenter(") and "1 threads" in out.splitlines()[0]
    assert (
        "| case | wall median [ms] | wall min [ms] | / one pass | CPU median [ms] | / one pass |"
        in out
    )
    cases = [line.split("|")[1].strip() for line in out.splitlines() if line.startswith("| ")]
    assert cases[1:] == ["one pass", "2 samples", "2 sequential"]
