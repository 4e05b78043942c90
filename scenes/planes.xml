<scene version="3.0.0">
    <!-- Fronto-parallel emissive textured planes at depths 2, 3 and 4.5 in front of a
         background at depth 8.  Unlit: area emitters with bitmap radiance, path depth 1. -->
    <default name="texdir" value="."/>
    <integrator type="path">
        <integer name="max_depth" value="1"/>
    </integrator>

    <shape type="rectangle" id="near">
        <transform name="to_world">
            <scale x="0.3" y="0.3"/>
            <rotate y="1" angle="180"/>
            <translate x="0.25" y="0.2" z="2"/>
        </transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance">
                <string name="filename" value="$texdir/astronaut.png"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="middle">
        <transform name="to_world">
            <scale x="0.55" y="0.55"/>
            <rotate y="1" angle="180"/>
            <translate x="-0.35" y="-0.2" z="3"/>
        </transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance">
                <string name="filename" value="$texdir/coffee.png"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="far">
        <transform name="to_world">
            <scale x="0.7" y="0.7"/>
            <rotate y="1" angle="180"/>
            <translate x="0.9" y="-0.6" z="4.5"/>
        </transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance">
                <string name="filename" value="$texdir/checker.png"/>
            </texture>
        </emitter>
    </shape>

    <shape type="rectangle" id="background">
        <transform name="to_world">
            <scale x="4.5" y="4.5"/>
            <rotate y="1" angle="180"/>
            <translate z="8"/>
        </transform>
        <emitter type="area">
            <texture type="bitmap" name="radiance">
                <string name="filename" value="$texdir/noise.png"/>
            </texture>
        </emitter>
    </shape>
</scene>
