"""Rewrite dwmr/runs/part_options.py, the built-in parts' options that `dwmr run --help` lists, from
the factories' signatures (it imports every part, MuJoCo included). Run it after adding a built-in
part or changing one's options; tests/test_registry.py fails until then.

    python tools/part_options.py
"""
from pathlib import Path

from dwmr.runs import part_options
from dwmr.runs.registry import option_table_source

if __name__ == "__main__":
    Path(part_options.__file__).write_text(option_table_source())
    print(f"{part_options.__file__}: rewritten")
