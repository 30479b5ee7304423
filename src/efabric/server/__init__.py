"""efabric.server"""
