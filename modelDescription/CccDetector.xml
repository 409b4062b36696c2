<?xml version="1.0" encoding="UTF-8"?>
<!-- The single source of truth for CccDetector's interface: fmu-detector reads this file at
     build time (value references, start values, ranges, GUID), and `bogie pack` ships
     it as the FMU's modelDescription.xml. Value references are dense, in document
     order, unique across types. Change the GUID when the interface changes. -->
<fmiModelDescription
  fmiVersion="2.0"
  modelName="CccDetector"
  guid="{3ea763bc-7784-4a45-b036-89c198eaafa9}"
  description="Damper-fault detector for a two-axle bogie: the cross-correlation coefficient of the frame accelerations above the two axles at the wheelbase lag (Dumitriu 2019), speed-tracking band-pass, peak-lag search, and a verdict against a healthy reference by speed (a data file: shipped, calibrated for the user&apos;s vehicle, or learned online) that names the axle or both."
  author="Bogie damper monitoring project"
  version="3.2.0"
  copyright="Bogie damper monitoring project"
  license="MIT"
  generationTool="model-description (hand-written XML)"
  variableNamingConvention="structured"
  numberOfEventIndicators="0">

  <CoSimulation
    modelIdentifier="CccDetector"
    needsExecutionTool="false"
    canHandleVariableCommunicationStepSize="true"
    canInterpolateInputs="false"
    maxOutputDerivativeOrder="0"
    canRunAsynchronuously="false"
    canBeInstantiatedOnlyOncePerProcess="false"
    canNotUseMemoryManagementFunctions="true"
    canGetAndSetFMUstate="true"
    canSerializeFMUstate="true"
    providesDirectionalDerivative="false"/>

  <UnitDefinitions>
    <Unit name="1"/>
    <Unit name="m"><BaseUnit m="1"/></Unit>
    <Unit name="s"><BaseUnit s="1"/></Unit>
    <Unit name="Hz"><BaseUnit s="-1"/></Unit>
    <Unit name="m/s"><BaseUnit m="1" s="-1"/><DisplayUnit name="km/h" factor="3.6"/></Unit>
    <Unit name="m/s2"><BaseUnit m="1" s="-2"/></Unit>
    <Unit name="1/h"><BaseUnit s="-1" factor="0.0002777777777777778"/></Unit>
  </UnitDefinitions>

  <LogCategories>
    <Category name="logStatusError" description="Errors: bad arguments, wrong call order, invalid parameters, failed steps"/>
    <Category name="logStatusWarning" description="Warnings: a reference that does not fit, a speed outside the reference, unusable band-pass, aliasing"/>
    <Category name="logCalls" description="Every FMI function call with its arguments"/>
    <Category name="logEvents" description="Model events: grid rate, buffer sizes, the reference loaded, learning done, alarms raised and cleared"/>
  </LogCategories>

  <DefaultExperiment startTime="0" stopTime="20" stepSize="0.00048828125"/>

  <!-- What the FMI 3.0 edition (generated from this file by `bogie pack`) says beyond
       FMI 2.0: fmi3DoStep returns early at the grid sample whose window changes fault or
       sensor_fault, when the master allows it; and its array outputs (FMI 2.0 has no
       arrays), on value references after FMI 3.0's time (50). FMI 2.0's schema allows
       one element in a Tool: everything is in <Edition>. -->
  <VendorAnnotations>
    <Tool name="fmi3-edition">
      <Edition>
        <CoSimulation mightReturnEarlyFromDoStep="true"/>
        <Arrays>
          <Float64 name="ccc_lags" valueReference="51" causality="output" variability="discrete" description="The lags of ccc_curve relative to the wheelbase lag tau: 0.5 to 1.5 in 64 equal steps"><Dimension start="65"/></Float64>
          <Float64 name="ccc_curve" valueReference="52" causality="output" variability="discrete" description="The correlation coefficient of the latest window at the lags ccc_lags times tau (its value at 1 is ccc; NaN before the first window)"><Dimension start="65"/></Float64>
          <Float64 name="features" valueReference="53" causality="output" variability="discrete" description="The feature vector of the latest window: ccc, asymmetry C(1.25 tau) - C(0.75 tau), peak shift (tau_peak - tau)/tau, ln(rms2/rms1), C(0), C(tau/2), C(3 tau/2)"><Dimension start="7"/></Float64>
        </Arrays>
      </Edition>
    </Tool>
  </VendorAnnotations>

  <ModelVariables>
    <!-- 1 --><ScalarVariable name="wheelbase" valueReference="0" causality="parameter" variability="fixed" description="Bogie wheelbase 2 a_b: the lag is tau = -wheelbase/V">
      <Real unit="m" start="2.5" min="0"/></ScalarVariable>
    <!-- 2 --><ScalarVariable name="window" valueReference="1" causality="parameter" variability="fixed" description="Window length T of the CCC (and of rms1, rms2); must exceed the largest lag 1.5 wheelbase/v_min">
      <Real unit="s" start="8" min="0"/></ScalarVariable>
    <!-- 3 --><ScalarVariable name="update_interval" valueReference="2" causality="parameter" variability="fixed" description="Time between window evaluations (rounded to whole samples, at least one)">
      <Real unit="s" start="0.5" min="0"/></ScalarVariable>
    <!-- 4 --><ScalarVariable name="lambda_min" valueReference="3" causality="parameter" variability="fixed" description="Shortest track wavelength of the band-pass: upper edge f = V/lambda_min">
      <Real unit="m" start="3" min="0"/></ScalarVariable>
    <!-- 5 --><ScalarVariable name="lambda_max" valueReference="4" causality="parameter" variability="fixed" description="Longest track wavelength of the band-pass: lower edge f = V/lambda_max">
      <Real unit="m" start="120" min="0"/></ScalarVariable>
    <!-- 6 --><ScalarVariable name="filter" valueReference="5" causality="parameter" variability="fixed" description="Band-pass both channels to the track-wavelength band at the current speed (Butterworth, filter_order sections)">
      <Boolean start="true"/></ScalarVariable>
    <!-- 7 --><ScalarVariable name="filter_order" valueReference="6" causality="parameter" variability="fixed" description="Butterworth prototype order of the band-pass (biquad sections; the band-pass has twice this order)">
      <Integer start="4" min="1" max="8"/></ScalarVariable>
    <!-- 8 --><ScalarVariable name="threshold" valueReference="7" causality="parameter" variability="tunable" description="Limit of the fault score max(score1, score2): a window above it is in the failure area">
      <Real unit="1" start="6"/></ScalarVariable>
    <!-- 9 --><ScalarVariable name="alarm_windows" valueReference="8" causality="parameter" variability="tunable" description="Consecutive windows in the failure area before fault (and fault_bare) is raised">
      <Integer start="4" min="1"/></ScalarVariable>
    <!-- 10 --><ScalarVariable name="v_min" valueReference="9" causality="parameter" variability="fixed" description="Lowest usable speed: below it windows are not valid (and the lag range is sized for it)">
      <Real unit="m/s" start="15" min="0" max="150"/></ScalarVariable>
    <!-- 11 --><ScalarVariable name="bare_limit" valueReference="10" causality="parameter" variability="tunable" description="CCC limit of the paper's bare method (output fault_bare): CCC at tau below it is in its failure area">
      <Real unit="1" start="0.85" min="-1" max="1"/></ScalarVariable>
    <!-- 12 --><ScalarVariable name="wheel_diameter" valueReference="11" causality="parameter" variability="fixed" description="Wheel diameter D: with the filter on, a notch (Q = 4) follows the wheel-rotation line V/(pi D) on both channels (0.92 m: the 13.15 Hz line at 137 km/h measured in the paper); 0 for no notch">
      <Real unit="m" start="0.92" min="0"/></ScalarVariable>
    <!-- 13 --><ScalarVariable name="a1" valueReference="12" causality="input" variability="continuous" description="Bogie frame vertical acceleration above axle 1 (leading); held over each communication step and sampled on the detector&apos;s own grid (grid_rate)">
      <Real unit="m/s2" start="0"/></ScalarVariable>
    <!-- 14 --><ScalarVariable name="a2" valueReference="13" causality="input" variability="continuous" description="Bogie frame vertical acceleration above axle 2 (trailing); held over each communication step and sampled on the detector&apos;s own grid (grid_rate)">
      <Real unit="m/s2" start="0"/></ScalarVariable>
    <!-- 15 --><ScalarVariable name="V" valueReference="14" causality="input" variability="continuous" description="Running speed; V = 0 or V below v_min gives valid = false">
      <Real unit="m/s" displayUnit="km/h" start="38.05555555555556" min="0" max="150"/></ScalarVariable>
    <!-- 16 --><ScalarVariable name="ccc" valueReference="15" causality="output" variability="continuous" description="CCC of the latest valid window at tau = -wheelbase/V (fractional lag, linear interpolation)">
      <Real unit="1"/></ScalarVariable>
    <!-- 17 --><ScalarVariable name="tau" valueReference="16" causality="output" variability="continuous" description="The lag tau = -wheelbase/V of the latest valid window">
      <Real unit="s"/></ScalarVariable>
    <!-- 18 --><ScalarVariable name="ccc_peak" valueReference="17" causality="output" variability="continuous" description="Largest CCC over lags 0.5 tau ... 1.5 tau (parabolic refinement)">
      <Real unit="1"/></ScalarVariable>
    <!-- 19 --><ScalarVariable name="tau_peak" valueReference="18" causality="output" variability="continuous" description="Lag of ccc_peak">
      <Real unit="s"/></ScalarVariable>
    <!-- 20 --><ScalarVariable name="rms1" valueReference="19" causality="output" variability="continuous" description="RMS of a1 (band-passed if filter) over the latest valid window">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 21 --><ScalarVariable name="rms2" valueReference="20" causality="output" variability="continuous" description="RMS of a2 (band-passed if filter) over the latest valid window">
      <Real unit="m/s2"/></ScalarVariable>
    <!-- 22 --><ScalarVariable name="valid" valueReference="21" causality="output" variability="discrete" description="The latest evaluation had a full window of finite samples at V &gt;= v_min, at a speed the reference covers (outputs hold the last valid window otherwise)">
      <Boolean/></ScalarVariable>
    <!-- 23 --><ScalarVariable name="fault" valueReference="22" causality="output" variability="discrete" description="Damper fault: alarm_windows consecutive windows with max(score1, score2, score_both) &gt; threshold">
      <Boolean/></ScalarVariable>
    <!-- 24 --><ScalarVariable name="suspect_axle" valueReference="23" causality="output" variability="discrete" description="Damper suspected: 0 none, 1 axle 1, 2 axle 2, 3 both axles (3 needs a reference with failure signatures: calibrated from the model, or the shipped one)">
      <Integer/></ScalarVariable>
    <!-- 25 --><ScalarVariable name="windows" valueReference="24" causality="output" variability="discrete" description="Valid windows evaluated">
      <Integer/></ScalarVariable>
    <!-- 26 --><ScalarVariable name="score1" valueReference="25" causality="output" variability="continuous" description="Fault score for the axle-1 damper (standard normal on a healthy bogie)">
      <Real unit="1"/></ScalarVariable>
    <!-- 27 --><ScalarVariable name="score2" valueReference="26" causality="output" variability="continuous" description="Fault score for the axle-2 damper (standard normal on a healthy bogie)">
      <Real unit="1"/></ScalarVariable>
    <!-- 28 --><ScalarVariable name="fault_bare" valueReference="27" causality="output" variability="discrete" description="The paper's bare method: alarm_windows consecutive windows with ccc &lt; bare_limit">
      <Boolean/></ScalarVariable>
    <!-- 29 --><ScalarVariable name="sample_rate" valueReference="28" causality="output" variability="discrete" description="Rate of the detector&apos;s sample grid: grid_rate, or 1/h of the first communication step when grid_rate = 0 (0 before that step)">
      <Real unit="Hz"/></ScalarVariable>
    <!-- 30 --><ScalarVariable name="sum_rate" valueReference="29" causality="parameter" variability="fixed" description="Rate at which the lagged products a1(t+tau)*a2(t) enter the window sums after the band-pass: every D = max(1, floor(sample_rate/sum_rate))-th sample, every lag kept at full resolution. Alias-free while sum_rate exceeds 2 V/lambda_min, the top of the products' band (the default 128 Hz covers V up to 192 m/s with lambda_min = 3 m; a warning is logged once if V goes beyond); must exceed 2 v_min/lambda_min. 0: products at every sample. Ignored (every sample) with filter = false">
      <Real unit="Hz" start="128" min="0"/></ScalarVariable>
    <!-- 31 --><ScalarVariable name="grid_rate" valueReference="30" causality="parameter" variability="fixed" description="Rate of the detector&apos;s own sample grid, independent of the master&apos;s steps: the inputs are held over each communication step, and every grid time in [t, t + h) takes them; window, hop and lags are counted on this grid. 0: the rate 1/h of the first communication step">
      <Real unit="Hz" start="2048" min="0" max="65536"/></ScalarVariable>
    <!-- 32 --><ScalarVariable name="reference" valueReference="31" causality="parameter" variability="fixed" description="The healthy reference (a CccDetector reference file, format version 2): a path or a file: URI. Empty: the one shipped in resources/ (Minden-Deutz bogie, ORE B176 track; used only if the detector&apos;s wheelbase, lambda band, filter, filter order and window are those it was made for, else no verdict and a warning). &quot;none&quot;: no verdict. A file given here must have been made for these parameters, or initialisation fails">
      <String start=""/></ScalarVariable>
    <!-- 33 --><ScalarVariable name="learn_time" valueReference="32" causality="parameter" variability="fixed" description="Commissioning: for this long from the start the input is taken as healthy and the detector learns its baseline by speed bin (10 km/h; at least 128 s of windows per bin); then it monitors the learned speeds. The failure signatures come from a reference given in reference (if it covers the learned speeds), else from the vehicle-independent rule (which names axle 1 or 2, never both). 0: no learning">
      <Real unit="s" start="0" min="0"/></ScalarVariable>
    <!-- 34 --><ScalarVariable name="learning" valueReference="33" causality="output" variability="discrete" description="The detector is learning its healthy baseline (learn_time): no verdict yet">
      <Boolean/></ScalarVariable>
    <!-- 35 --><ScalarVariable name="score_both" valueReference="34" causality="output" variability="continuous" description="Fault score for a failure of both dampers (standard normal on a healthy bogie; 0 without failure signatures)">
      <Real unit="1"/></ScalarVariable>
    <!-- 36 --><ScalarVariable name="learned_reference" valueReference="35" causality="output" variability="discrete" description="After learning: the learned reference as a reference file (TOML text, save it and give it as reference); empty before">
      <String/></ScalarVariable>
    <!-- 37 --><ScalarVariable name="v_max" valueReference="36" causality="parameter" variability="fixed" description="Highest usable speed: above it windows are not valid (the window's distance buffers are sized for it)">
      <Real unit="m/s" start="70" min="0" max="150"/></ScalarVariable>
    <!-- 38 --><ScalarVariable name="max_speed_change" valueReference="37" causality="parameter" variability="fixed" description="Largest speed change within a window, relative to its mean speed ((max - min)/mean over the window): a window in which the train accelerated or braked more is not valid and never raises an alarm">
      <Real unit="1" start="0.5" min="0"/></ScalarVariable>
    <!-- 39 --><ScalarVariable name="speed_tolerance" valueReference="38" causality="parameter" variability="fixed" description="Relative error of the speed input V that the verdict tolerates: each window is scored at the speed scale within +-speed_tolerance that fits it best (the lag of the correlation peak tells the true speed); a larger error is logged as a warning (0: V taken as exact)">
      <Real unit="1" start="0.05" min="0" max="0.2"/></ScalarVariable>
    <!-- 40 --><ScalarVariable name="gain_tolerance" valueReference="39" causality="parameter" variability="fixed" description="Relative gain mismatch between the two accelerometers that the verdict tolerates: the ratio rms2/rms1 may be off by a factor within 1 +- gain_tolerance (0: the gains taken as equal)">
      <Real unit="1" start="0.1" min="0" max="0.5"/></ScalarVariable>
    <!-- 41 --><ScalarVariable name="sensor_fault" valueReference="40" causality="output" variability="discrete" description="Accelerometer fault: 0 none, 1 a1, 2 a2, 3 both (dead or disconnected, stuck, clipping, spikes or bursts, a sudden gain change, non-finite samples); while a channel is faulty there is no damper verdict (valid = false, fault = false)">
      <Integer/></ScalarVariable>
    <!-- 42 --><ScalarVariable name="speed_error" valueReference="41" causality="output" variability="discrete" description="Relative error of the speed input estimated from the correlation peak over the recent windows: V/V_true - 1 (0 until known)">
      <Real unit="1"/></ScalarVariable>
    <!-- 43 --><ScalarVariable name="alarm_degree" valueReference="42" causality="parameter" variability="tunable" description="Raise fault on the estimated severity instead of the scores: when the larger of degree1 and degree2 is at or above alarm_degree in alarm_windows consecutive windows (suspect_axle 3 when both are); 0: off, fault from the scores (ignored, fault from the scores, where the degrees are not defined)">
      <Real unit="1" start="0" min="0" max="1"/></ScalarVariable>
    <!-- 44 --><ScalarVariable name="degree_memory" valueReference="43" causality="parameter" variability="fixed" description="Memory of the severity estimate: degree1 and degree2 fit the mean of the windows of about the last degree_memory seconds (all windows while fewer are in) to the failure signatures; longer is steadier and follows a wearing damper later">
      <Real unit="s" start="30" min="0"/></ScalarVariable>
    <!-- 45 --><ScalarVariable name="trend_time" valueReference="44" causality="parameter" variability="fixed" description="Time constant of degree_rate: the slope of the larger degree over the windows weighted exp(-age/trend_time)">
      <Real unit="s" start="600" min="0"/></ScalarVariable>
    <!-- 46 --><ScalarVariable name="degree1" valueReference="45" causality="output" variability="discrete" description="Estimated loss of damping of the axle-1 damper (0 healthy ... 1 no damping left), from the recent windows fitted to the reference&apos;s failure signatures, updated every window; -1 where not defined: no window yet, learning, or a reference without failure signatures (the vehicle-independent rule)">
      <Real unit="1"/></ScalarVariable>
    <!-- 47 --><ScalarVariable name="degree2" valueReference="46" causality="output" variability="discrete" description="Estimated loss of damping of the axle-2 damper, as degree1">
      <Real unit="1"/></ScalarVariable>
    <!-- 48 --><ScalarVariable name="degree1_sd" valueReference="47" causality="output" variability="discrete" description="One-sigma uncertainty of degree1, from the healthy covariance and the number of windows in the estimate (overlap counted); -1 where degree1 is not defined">
      <Real unit="1"/></ScalarVariable>
    <!-- 49 --><ScalarVariable name="degree2_sd" valueReference="48" causality="output" variability="discrete" description="One-sigma uncertainty of degree2, as degree1_sd">
      <Real unit="1"/></ScalarVariable>
    <!-- 50 --><ScalarVariable name="degree_rate" valueReference="49" causality="output" variability="discrete" description="Trend of the larger degree: its least-squares change per hour over the windows weighted exp(-age/trend_time) (0 until the windows span about half of trend_time, or where the degrees are not defined)">
      <Real unit="1/h"/></ScalarVariable>
  </ModelVariables>

  <ModelStructure>
    <Outputs>
      <Unknown index="16" dependencies=""/>
      <Unknown index="17" dependencies=""/>
      <Unknown index="18" dependencies=""/>
      <Unknown index="19" dependencies=""/>
      <Unknown index="20" dependencies=""/>
      <Unknown index="21" dependencies=""/>
      <Unknown index="22" dependencies=""/>
      <Unknown index="23" dependencies=""/>
      <Unknown index="24" dependencies=""/>
      <Unknown index="25" dependencies=""/>
      <Unknown index="26" dependencies=""/>
      <Unknown index="27" dependencies=""/>
      <Unknown index="28" dependencies=""/>
      <Unknown index="29" dependencies=""/>
      <Unknown index="34" dependencies=""/>
      <Unknown index="35" dependencies=""/>
      <Unknown index="36" dependencies=""/>
      <Unknown index="41" dependencies=""/>
      <Unknown index="42" dependencies=""/>
      <Unknown index="46" dependencies=""/>
      <Unknown index="47" dependencies=""/>
      <Unknown index="48" dependencies=""/>
      <Unknown index="49" dependencies=""/>
      <Unknown index="50" dependencies=""/>
    </Outputs>
    <InitialUnknowns>
      <Unknown index="16"/>
      <Unknown index="17"/>
      <Unknown index="18"/>
      <Unknown index="19"/>
      <Unknown index="20"/>
      <Unknown index="21"/>
      <Unknown index="22"/>
      <Unknown index="23"/>
      <Unknown index="24"/>
      <Unknown index="25"/>
      <Unknown index="26"/>
      <Unknown index="27"/>
      <Unknown index="28"/>
      <Unknown index="29"/>
      <Unknown index="34"/>
      <Unknown index="35"/>
      <Unknown index="36"/>
      <Unknown index="41"/>
      <Unknown index="42"/>
      <Unknown index="46"/>
      <Unknown index="47"/>
      <Unknown index="48"/>
      <Unknown index="49"/>
      <Unknown index="50"/>
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
