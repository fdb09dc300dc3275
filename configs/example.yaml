# A small sweep: the Oracle and the do-nothing robot, scripted user, three households.
# initiative sweep configs/example.yaml --jobs 2
name: example
robots: [oracle, nothing]
users: [scripted]
households: [A, B, C]
seeds: [0]
loop: {warmup_days: 5, max_moves_per_tick: 8}
