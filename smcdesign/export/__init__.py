"""Export: firmware C of the controller, generated C code of the controller step, gain
tables.

* :mod:`smcdesign.export.firmware` — firmware-ready C of the sliding mode controllers
  (init/reset/step, params struct, float32 build, gain schedule; ``smcdesign codegen``);
* :mod:`smcdesign.export.ccode` — the controller step of any controller through CasADi's
  code generator (double precision, the constants baked in), and compiling C;
* :mod:`smcdesign.export.tables` — gain tables as CSV, JSON and C header.
"""

from smcdesign.export._common import atomic_write_set
from smcdesign.export.ccode import (
    C_FLAGS,
    ControllerCode,
    compile_c,
    find_c_compiler,
    generate_controller_c,
    harness_source,
)
from smcdesign.export.firmware import (
    FirmwareCode,
    generate_firmware,
    harness_step_lines,
    schedule_header,
    split_position,
    study_firmware,
)
from smcdesign.export.tables import (
    gain_table_csv,
    gain_table_header,
    gain_table_json,
    interpolate_gains,
    read_gain_table,
    write_gain_table,
)

__all__ = [
    "gain_table_csv",
    "gain_table_json",
    "gain_table_header",
    "write_gain_table",
    "read_gain_table",
    "interpolate_gains",
    "ControllerCode",
    "generate_controller_c",
    "harness_source",
    "find_c_compiler",
    "compile_c",
    "C_FLAGS",
    "FirmwareCode",
    "generate_firmware",
    "study_firmware",
    "schedule_header",
    "split_position",
    "harness_step_lines",
    "atomic_write_set",
]
