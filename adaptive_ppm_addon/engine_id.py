"""The render engine's identifier (RenderEngine.bl_idname, scene.render.engine). Standard
library only: the command line finds the registered engine by it before the add-on is imported."""
ENGINE_ID = 'ADAPTIVE_PPM'
