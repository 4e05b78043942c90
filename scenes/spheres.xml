<scene version="3.0.0">
    <!-- Curved emissive objects with continuous depth: two textured spheres and a vertical
         cylinder in front of a textured background at depth 6. -->
    <default name="texdir" value="."/>
    <integrator type="path">
        <integer name="max_depth" value="1"/>
    </integrator>

    <shape type="sphere" id="near_sphere">
        <point name="center" x="0.3" y="0.25" z="2.5"/>
        <float name="radius" value="0.35"/>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/checker.png"/></texture>
        </emitter>
    </shape>
    <shape type="sphere" id="far_sphere">
        <point name="center" x="-0.55" y="-0.3" z="3.8"/>
        <float name="radius" value="0.6"/>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/chelsea.png"/></texture>
        </emitter>
    </shape>
    <shape type="cylinder" id="column">
        <point name="p0" x="0.75" y="-2" z="3.2"/>
        <point name="p1" x="0.75" y="2" z="3.2"/>
        <float name="radius" value="0.18"/>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/brick.png"/></texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="background">
        <transform name="to_world"><scale x="3.2" y="3.2"/><rotate y="1" angle="180"/><translate z="6"/></transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/noise.png"/></texture>
        </emitter>
    </shape>
</scene>
