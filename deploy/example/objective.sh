#!/bin/sh
# A stand-in for a training run, for the recipes and their tests: besd gives it the trial's
# parameters and budget in its environment; it prints the score as its last line. Lowest near
# x = 0.3, y = 0.5; a larger budget tau measures it with less bias.
exec awk -v x="$BESD_PARAM_X" -v y="$BESD_PARAM_Y" -v tau="$BESD_TAU" \
    'BEGIN { printf "%.17g\n", (x - 0.3) ^ 2 + 0.25 * (y - 0.5) ^ 2 + 5 / tau }'
