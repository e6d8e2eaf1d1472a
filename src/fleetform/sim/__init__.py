"""fleetform.sim"""
