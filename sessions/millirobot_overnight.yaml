# An overnight session on the (simulated) millirobot coil rig: the three no-prior learning
# runs of robot 1, then the transferred-prior runs of robot 2, between 22:00 and 06:30.
#   gaitctl session run sessions/millirobot_overnight.yaml --dry-run
#   gaitctl session install sessions/millirobot_overnight.yaml --cron "0 22 * * *"
name: millirobot-overnight
rig: hardware_profiles/millirobot_sim.yaml
rig_wait: 10m            # an interactive run still on the rig gets ten minutes to finish
queue:
  - recipe: recipes/millirobot/no_prior_robot1.yaml
    seeds: [1, 2, 3]
  - recipe: recipes/bo_prior.yaml
    seeds: [1, 2, 3]
window: {start: "22:00", stop: "06:30"}
failure: {on_failure: continue, max_retries: 1}
results: results/sessions
