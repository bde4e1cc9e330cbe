"""Stage 2 (paper §3.4): env, rewards, guided PPO refiner, variants, runner, deployment.

Modules: env (NavEnv), rewards (Table tab:reward_function_detailed), navrl (baseline reward),
gae, storage, ppo (guided PPO), ppo_config (its hyper-parameters), refiner (actor-critic), guidance (λ, scale, L_guide),
variants, adapt (runner, ETT), checkpoint, policy (eval registry), validation, deploy.
"""
