#!/usr/bin/env bash
# Compiles every pgfplots figure (*.tex) in the given folders with pdflatex, each inside a
# plain `article`, twice: at the figures' own default size and with \figurewidth and
# \figureheight defined by the document (matlab2tikz's convention). Fails on any LaTeX
# error. Needs pdflatex with pgfplots (Debian: texlive-latex-base texlive-pictures).
#   scripts/compile-figures.sh results results/ablations
set -euo pipefail
[ $# -ge 1 ] || { echo "usage: $0 FOLDER..." >&2; exit 2; }
command -v pdflatex >/dev/null || { echo "pdflatex not found (apt-get install texlive-latex-base texlive-pictures)" >&2; exit 1; }
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
count=0
for dir in "$@"; do
    shopt -s nullglob
    figures=("$dir"/*.tex)
    [ ${#figures[@]} -gt 0 ] || { echo "no .tex figures in $dir" >&2; exit 1; }
    for fig in "${figures[@]}"; do
        name=$(basename "$fig" .tex)
        cp "$fig" "$work/$name.tex"
        for variant in default sized; do
            doc="$work/doc-$name-$variant.tex"
            {
                echo '\documentclass{article}'
                echo '\usepackage{pgfplots}'
                echo '\pgfplotsset{compat=1.16}'
                if [ "$variant" = sized ]; then
                    echo '\newlength\figurewidth\setlength\figurewidth{6cm}'
                    echo '\newlength\figureheight\setlength\figureheight{4cm}'
                fi
                echo '\begin{document}'
                echo "\\input{$name.tex}"
                echo '\end{document}'
            } > "$doc"
            if ! (cd "$work" && pdflatex -interaction=nonstopmode -halt-on-error "$(basename "$doc")" > "$doc.log" 2>&1); then
                echo "LaTeX failed on $fig ($variant size):" >&2
                grep -A5 '^!' "$work/$(basename "$doc" .tex).log" >&2 || tail -20 "$doc.log" >&2
                exit 1
            fi
            count=$((count + 1))
        done
    done
done
echo "compiled $count figure documents without a LaTeX error"
