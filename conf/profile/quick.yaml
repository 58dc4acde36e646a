# @package _global_
# quick (the default): every table and figure at reduced size, well under an hour on 2 cores.
profile: quick
