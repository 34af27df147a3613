"""openad_gym.affordance"""
