"""The generative process: vehicles, road, collisions and scenarios. Knows nothing of the agent."""
