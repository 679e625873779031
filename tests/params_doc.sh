#!/usr/bin/env bash
# docs/parameters.md is the parameter table as `accumctl params --markdown` writes it: a
# parameter added, renamed, re-ranged or re-documented in the table without the page fails here.
# usage: params_doc.sh ACCUMCTL DOCS/parameters.md
a=$1 page=$2
if diff -u "$page" <("$a" params --markdown) >/tmp/params_doc.$$; then
    echo "params_doc: $page is the table ($(grep -c '^| `' "$page") parameters)"
    rm -f /tmp/params_doc.$$
    exit 0
fi
head -40 /tmp/params_doc.$$
rm -f /tmp/params_doc.$$
echo "params_doc: FAIL: $page differs from the table; write it again with:"
echo "  accumctl params --markdown > docs/parameters.md"
exit 1
