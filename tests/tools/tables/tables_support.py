"""Shared by the table tests: every output of the pipeline, and the verb run in-process."""
from __future__ import annotations

import argparse

from tools.tables import c_header, cli, contract_doc, dbc_codec, design, fixed, qformat_doc, sensor_doc

#: (module, attribute) of every output of `ladder tables generate`
OUTPUTS = ((design, "OUTPUT_PATH"), (fixed, "OUTPUT_PATH"), (c_header, "OUTPUT_PATH"),
           (sensor_doc, "DOC_PATH"), (qformat_doc, "DOC_PATH"), (contract_doc, "DOC_PATH"),
           (dbc_codec, "HEADER_PATH"), (dbc_codec, "SOURCE_PATH"), (dbc_codec, "BUS_PATH"))


def run(action: str, *options: str) -> int:
    """`ladder tables ACTION OPTIONS` through the verb's own parser."""
    parser = argparse.ArgumentParser()
    cli.add_arguments(parser)
    return cli.main(parser.parse_args([action, *options]))
