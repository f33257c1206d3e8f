"""agents: baselines and stable-baselines3 agents searching for the minimal fluidizing drive."""
