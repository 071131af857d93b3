#!/usr/bin/env python3
"""Rewrite the generated parameter tables of docs/parameters.md from parameters.yaml.

    python scripts/gen_param_docs.py          # rewrite the tables in place
    python scripts/gen_param_docs.py --check  # exit 1 if the doc and the schema differ

Only the part between the two markers (``param_schema.DOC_BEGIN`` / ``DOC_END``) is
generated; the text around it is written by hand. The test
``test_param_schema.py::test_docs_parameter_tables_match_the_schema`` runs the check.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

DOC = Path(__file__).resolve().parents[1] / 'docs' / 'parameters.md'


def render(text: str) -> str:
    from sea_vsic_ros import param_schema as schema
    begin, end = text.find(schema.DOC_BEGIN), text.find(schema.DOC_END)
    if begin < 0 or end < begin:
        raise SystemExit(f'{DOC}: the markers of the generated tables are missing')
    tail = text[end + len(schema.DOC_END):].lstrip('\n')
    return text[:begin] + schema.markdown() + ('\n' + tail if tail else '')


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--check', action='store_true')
    a = ap.parse_args(argv)
    text = DOC.read_text(encoding='utf-8')
    new = render(text)
    if a.check:
        if new != text:
            print(f'{DOC} differs from parameters.yaml: run scripts/gen_param_docs.py',
                  file=sys.stderr)
            return 1
        return 0
    DOC.write_text(new, encoding='utf-8')
    return 0


if __name__ == '__main__':
    sys.exit(main())
