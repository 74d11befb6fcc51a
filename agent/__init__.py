"""Learning to drive: REINFORCE, DDPG, their exploration noise and policies."""
