<scene version="3.0.0">
    <!-- A textured plane slanted by 55 degrees about the vertical axis (depth from about
         1.9 to 4.9 across the image) in front of a background at depth 7. -->
    <default name="texdir" value="."/>
    <integrator type="path">
        <integer name="max_depth" value="1"/>
    </integrator>

    <shape type="rectangle" id="slanted">
        <transform name="to_world">
            <scale x="1.8" y="0.7"/>
            <rotate y="1" angle="180"/>
            <rotate y="1" angle="55"/>
            <translate x="0.1" z="3.4"/>
        </transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/gravel.png"/></texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="background">
        <transform name="to_world"><scale x="3.6" y="3.6"/><rotate y="1" angle="180"/><translate z="7"/></transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/coffee.png"/></texture>
        </emitter>
    </shape>
</scene>
