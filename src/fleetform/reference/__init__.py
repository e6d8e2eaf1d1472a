"""fleetform.reference"""
