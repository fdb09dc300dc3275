# How robust is each method to a noisier adaptive person? (rule-based adaptive user, seeded noise)
# initiative sweep configs/adaptive_noise.yaml --jobs 2
name: adaptive_noise
robots: [oracle, gap]
users: [adaptive]
households: [A, B, C]
seeds: [0, 1]
user_grid:
  noise: [0.0, 0.1, 0.3]
