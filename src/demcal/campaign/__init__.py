"""demcal.campaign"""
