"""Layout of the accumulator's per-tracer hot record and of its scalar sums.

``hot[t, :]`` (float64, H_COLUMNS = 16 columns = 128 bytes, one aligned pair of cache
lines) holds everything a row of tracer t reads or writes except its position buffer:
``H_SEEN`` (rows seen, int64 through the int view ``hoti``), ``H_LAST`` (time of its last
row) and the N_SUMS scalar sums ``hot[t, H_SUMS + S_*]``; columns 2, 3 and 15 are free.
"""

# Columns of the per-tracer scalar sums (the order of totals["sums"]).
S_PATH = 0        # sum |r_i|
S_FREE_TIME = 1   # sum tau_i (time between consecutive counted collisions)
S_FREE_TIME2 = 2  # sum tau_i^2
S_COS = 3         # sum cos(theta12) between v_pre and v_post
S_OMEGA = 4       # sum (v2/v1) cos(theta12)
S_V1_OVER_V2 = 5  # sum v1/v2
S_V1 = 6          # sum |v_pre|
S_V2 = 7          # sum |v_post|
S_V1SQ = 8        # sum |v_pre|^2
S_V2SQ = 9        # sum |v_post|^2
S_PATH4 = 10      # sum |r_i|^4 (spread of r^2)
N_SUMS = 11

# Columns of the per-tracer hot record (float64; H_SEEN is int64 in the int view).
H_SEEN = 0        # rows of the tracer seen (discarded ones included)
H_LAST = 1        # time of its last row
H_SUMS = 4        # 4 .. 14: the sums S_*
H_COLUMNS = 16
