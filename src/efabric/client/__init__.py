"""efabric.client"""
