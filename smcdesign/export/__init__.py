"""Export: generated C code of the controller step, gain tables."""

from smcdesign.export.ccode import (
    C_FLAGS,
    ControllerCode,
    compile_c,
    find_c_compiler,
    generate_controller_c,
    harness_source,
)
from smcdesign.export.tables import (
    gain_table_csv,
    gain_table_header,
    gain_table_json,
    write_gain_table,
)

__all__ = [
    "gain_table_csv",
    "gain_table_json",
    "gain_table_header",
    "write_gain_table",
    "ControllerCode",
    "generate_controller_c",
    "harness_source",
    "find_c_compiler",
    "compile_c",
    "C_FLAGS",
]
