"""openad_gym.perception"""
