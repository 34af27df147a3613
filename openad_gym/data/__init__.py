"""openad_gym.data"""
