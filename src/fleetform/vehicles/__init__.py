"""fleetform.vehicles"""
