#!/usr/bin/env python3
"""json_documented.py HELP_TXT [--keys KEYS_TXT] FILE.json...: exit 1 naming every key that a
--json object in FILE.json (its last line) emits but the text of 'vibro help json' (HELP_TXT)
does not mention. With --keys, the scene keys listed in KEYS_TXT ('vibro help keys', one per
line) are accepted too: a sweep's points name the keys they vary."""
import json
import re
import sys

words = set(re.findall(r"[A-Za-z_][A-Za-z_0-9]*", open(sys.argv[1]).read()))
files = sys.argv[2:]
if files[:1] == ["--keys"]:
    words |= set(open(files[1]).read().split())
    files = files[2:]
bad = []


def walk(o, where):
    if isinstance(o, dict):
        for k, v in o.items():
            if k not in words:
                bad.append("%s: %s" % (where, k))
            walk(v, where)
    elif isinstance(o, list):
        for v in o:
            walk(v, where)


for f in files:
    walk(json.loads(open(f).read().strip().splitlines()[-1]), f)
if bad:
    print("FAIL: keys --json emits that 'vibro help json' does not document:", ", ".join(bad))
    sys.exit(1)
