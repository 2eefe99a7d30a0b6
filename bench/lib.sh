# Shared by the bench scripts (source it): tools, cyclictest and the daemon's histograms
# in one format, and their quantiles read one way.
#
# Histogram lines: `KIND LOWER_US UPPER_US COUNT` (KIND wake, compute or sim), as
# `rtobd --latency-histogram` and bench/wake.rs write them. Quantiles are the upper
# edge of the bucket the rank falls in, for every program alike.

bench_need() { # COMMAND PACKAGE: install PACKAGE when COMMAND is missing
    command -v "$1" >/dev/null && return
    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$2" >/dev/null
}

bench_executable() { # BENCH: build `cargo bench --bench BENCH` and print its executable
    cargo bench --bench "$1" --no-run 2>&1 | sed -n 's/.*Executable .* (\(.*\))$/\1/p' | tail -1
}

# cyclictest ARGS... > histogram lines: runs cyclictest -q -h 20000 with ARGS and converts
# its histogram (bucket i counts [i, i+1) us; overflows at its maximum).
bench_cyclictest() {
    local f
    f=$(mktemp)
    cyclictest -q -h 20000 "$@" >"$f" 2>/dev/null || true
    awk '/^[0-9]+/ { if ($2 > 0) printf "wake %d %d %d\n", $1, $1 + 1, $2 }
         /# Max Latencies/ { max = $4 + 0 } /# Histogram Overflows/ { over = $4 + 0 }
         END { if (over > 0) printf "wake 20000 %d %d\n", max, over }' "$f"
    rm -f "$f"
}

# bench_config SRC DIR TAG [EXTRA_DAEMON_KEYS]: SRC with its socket in DIR, its services
# named after TAG, EXTRA_DAEMON_KEYS (lines) added to [daemon].
bench_config() {
    sed -E -e "s|^command-socket = .*|command-socket = \"$2/control.sock\"|" \
        -e "s|^\[daemon\]$|[daemon]\n${4:-}|" "$1"
    printf '\n[ipc]\nestimate-service = "%s/estimate"\nstatus-service = "%s/status"\n' "$3" "$3"
}

bench_q() { # FILE KIND P: the P-quantile (0..1; 1 = max) of KIND's lines, us
    awk -v k="$2" -v p="$3" '$1 == k { lo[n] = $2; hi[n] = $3; c[n] = $4; t += $4; n++ }
        END {
            if (t == 0) { print "-"; exit }
            for (i = 1; i < n; i++) { # insertion sort by lower edge (blocks interleave)
                a = lo[i]; b = hi[i]; d = c[i]
                for (j = i - 1; j >= 0 && lo[j] > a; j--) { lo[j + 1] = lo[j]; hi[j + 1] = hi[j]; c[j + 1] = c[j] }
                lo[j + 1] = a; hi[j + 1] = b; c[j + 1] = d
            }
            r = p * t; if (r < 1) r = 1; s = 0
            for (i = 0; i < n; i++) { s += c[i]; if (s >= r - 1e-9) { print hi[i]; exit } }
            print hi[n - 1]
        }' "$1"
}
bench_count() { awk -v k="$2" '$1 == k { t += $4 } END { print t + 0 }' "$1"; } # FILE KIND
bench_late() { awk -v p="$2" '$1 == "wake" && $2 >= p { t += $4 } END { print t + 0 }' "$1"; } # FILE PERIOD_US
bench_ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b > 0 && a != "-") printf "%.2f", a / b; else print "-" }'; }
