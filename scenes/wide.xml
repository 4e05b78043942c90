<scene version="3.0.0">
    <!-- Wide-baseline scene (the paper's Technicolor case): planes at depths 1.5 and 3
         before a background at 6, rendered with a baseline of 0.16. -->
    <default name="texdir" value="."/>
    <integrator type="path">
        <integer name="max_depth" value="1"/>
    </integrator>

    <shape type="rectangle" id="near">
        <transform name="to_world"><scale x="0.22" y="0.22"/><rotate y="1" angle="180"/><translate x="0.12" y="0.05" z="1.5"/></transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/astronaut.png"/></texture>
        </emitter>
    </shape>
    <shape type="rectangle" id="middle">
        <transform name="to_world"><scale x="0.45" y="0.45"/><rotate y="1" angle="180"/><translate x="-0.5" y="-0.3" z="3"/></transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/rocket.png"/></texture>
        </emitter>
    </shape>
    <shape type="rectangle" id="background">
        <transform name="to_world"><scale x="4" y="4"/><rotate y="1" angle="180"/><translate z="6"/></transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance"><string name="filename" value="$texdir/grass.png"/></texture>
        </emitter>
    </shape>
</scene>
