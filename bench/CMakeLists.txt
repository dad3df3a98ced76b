# speed-versus-error harness: added with the benchmark
