"""openad_gym.control"""
