"""openad_gym.objects"""
