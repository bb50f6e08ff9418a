"""The benchmark commands, `dwmr bench` and `dwmr throughput`."""
