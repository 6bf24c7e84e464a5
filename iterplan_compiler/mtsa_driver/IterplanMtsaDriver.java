/*
 * iterplan's headless driver for a user-supplied MTSA jar.
 *
 * MTSA's only command-line entry point never prints controllers, so this driver
 * calls the API the way the MTSA IDE does:
 *   new LTSCompiler(input, output, dir).compile();
 *   CompositeState cs = compiler.continueCompilation(NAME);
 *   TransitionSystemDispatcher.applyComposition(cs, output);
 * and writes the resulting LTS as JSON to the file given with --out.
 *
 * Everything MTSA-specific is reached through reflection, so this one source
 * compiles with plain javac (no MTSA on the classpath needed) and runs against
 * both package layouts: the 2014 jar (lts.*, dispatcher.*) and current MTSA
 * (ltsa.lts.*, ltsa.dispatcher.*). LTSInput/LTSOutput are implemented with
 * java.lang.reflect.Proxy because their package differs between versions too.
 *
 * Usage: IterplanMtsaDriver --spec FILE --out FILE.json (--composite NAME | --list) [--minimise]
 * Exit code 0 whenever the JSON was written (MTSA errors are reported inside it).
 */

import java.io.File;
import java.io.FileOutputStream;
import java.io.OutputStreamWriter;
import java.io.PrintWriter;
import java.io.StringWriter;
import java.io.Writer;
import java.lang.reflect.Constructor;
import java.lang.reflect.Field;
import java.lang.reflect.InvocationHandler;
import java.lang.reflect.InvocationTargetException;
import java.lang.reflect.Method;
import java.lang.reflect.Modifier;
import java.lang.reflect.Proxy;
import java.nio.charset.StandardCharsets;
import java.nio.file.Files;
import java.util.ArrayList;
import java.util.Collections;
import java.util.LinkedHashMap;
import java.util.List;
import java.util.Map;
import java.util.TreeSet;

public final class IterplanMtsaDriver {

    static final int DRIVER_PROTOCOL = 1;

    // Tried in order; the first class that loads decides the layout.
    static final String[] COMPILER_CLASSES = {
        "ltsa.lts.LTSCompiler", "ltsa.lts.parser.LTSCompiler", "lts.LTSCompiler",
    };
    static final String[] DISPATCHER_CLASSES = {
        "ltsa.dispatcher.TransitionSystemDispatcher", "dispatcher.TransitionSystemDispatcher",
    };

    /** Collects everything MTSA writes to its LTSOutput, line by line. */
    static final class Output implements InvocationHandler {
        final List<String> lines = new ArrayList<>();
        final StringBuilder current = new StringBuilder();

        public Object invoke(Object proxy, Method m, Object[] args) {
            String n = m.getName();
            if (n.equals("out") && args != null && args.length == 1) {
                current.append(String.valueOf(args[0]));
            } else if (n.equals("outln") && args != null && args.length == 1) {
                current.append(String.valueOf(args[0]));
                flush();
            } else if (n.equals("clearOutput")) {
                // The IDE clears its pane between runs; we keep the whole log.
            } else if (n.equals("toString")) {
                return "iterplan-output";
            } else if (n.equals("hashCode")) {
                return System.identityHashCode(proxy);
            } else if (n.equals("equals")) {
                return proxy == args[0];
            }
            return defaultValue(m.getReturnType());
        }

        void flush() {
            for (String l : current.toString().split("\n", -1)) lines.add(l);
            current.setLength(0);
        }

        List<String> all() {
            if (current.length() > 0) flush();
            return lines;
        }
    }

    /** LTSInput over a string, with LTSInputString's exact semantics (NUL past either end). */
    static final class Input implements InvocationHandler {
        final String src;
        int pos = -1;

        Input(String src) { this.src = src; }

        public Object invoke(Object proxy, Method m, Object[] args) {
            switch (m.getName()) {
                case "nextChar":
                    pos++;
                    return pos < src.length() ? src.charAt(pos) : '\u0000';
                case "backChar":
                    pos--;
                    if (pos < 0) { pos = 0; return '\u0000'; }
                    return src.charAt(pos);
                case "getMarker":
                    return pos;
                case "resetMarker":
                    pos = -1;
                    return null;
                case "toString":
                    return "iterplan-input";
                case "hashCode":
                    return System.identityHashCode(proxy);
                case "equals":
                    return proxy == args[0];
                default:
                    return defaultValue(m.getReturnType());
            }
        }
    }

    static Object defaultValue(Class<?> t) {
        if (!t.isPrimitive() || t == void.class) return null;
        if (t == boolean.class) return false;
        if (t == char.class) return '\u0000';
        if (t == long.class) return 0L;
        if (t == float.class) return 0f;
        if (t == double.class) return 0d;
        if (t == byte.class) return (byte) 0;
        if (t == short.class) return (short) 0;
        return 0;
    }

    // ------------------------------------------------------------------ main

    public static void main(String[] argv) throws Exception {
        System.setProperty("java.awt.headless", "true");
        String spec = null, out = null, composite = null;
        boolean minimise = false, list = false;
        for (int i = 0; i < argv.length; i++) {
            switch (argv[i]) {
                case "--spec": spec = argv[++i]; break;
                case "--out": out = argv[++i]; break;
                case "--composite": composite = argv[++i]; break;
                case "--minimise": minimise = true; break;
                case "--list": list = true; break;
                default:
                    System.err.println("IterplanMtsaDriver: unknown argument " + argv[i]);
                    System.exit(2);
            }
        }
        if (spec == null || out == null || (composite == null && !list)) {
            System.err.println("usage: IterplanMtsaDriver --spec FILE --out FILE.json "
                    + "(--composite NAME | --list) [--minimise]");
            System.exit(2);
        }
        Map<String, Object> result = new LinkedHashMap<>();
        result.put("protocol", DRIVER_PROTOCOL);
        Output output = new Output();
        try {
            run(new File(spec), composite, minimise, list, output, result);
        } catch (Throwable t) {
            // Anything unexpected is still reported as JSON, never as a bare stack trace.
            if (!result.containsKey("status")) {
                result.put("status", "error");
                result.put("error", describe(unwrap(t), null));
            }
        }
        result.put("messages", output.all());
        try (Writer w = new OutputStreamWriter(new FileOutputStream(out), StandardCharsets.UTF_8)) {
            w.write(toJson(result));
            w.write("\n");
        }
        // MTSA may leave non-daemon threads (GUI helpers, executors) behind.
        System.out.flush();
        System.err.flush();
        System.exit(0);
    }

    static void run(File spec, String composite, boolean minimise, boolean list,
                    Output output, Map<String, Object> result) throws Throwable {
        ClassLoader cl = IterplanMtsaDriver.class.getClassLoader();
        Class<?> compilerCls = firstClass(cl, COMPILER_CLASSES);
        Class<?> dispatcherCls = firstClass(cl, DISPATCHER_CLASSES);
        if (compilerCls == null || dispatcherCls == null) {
            result.put("status", "error");
            Map<String, Object> e = new LinkedHashMap<>();
            e.put("type", "driver");
            e.put("message", "no MTSA LTSCompiler/TransitionSystemDispatcher class on the classpath "
                    + "(is this an MTSA jar?)");
            result.put("error", e);
            return;
        }
        result.put("compiler_class", compilerCls.getName());
        result.put("dispatcher_class", dispatcherCls.getName());

        // The constructor (LTSInput, LTSOutput, String) tells us the interface types.
        Constructor<?> ctor = null;
        for (Constructor<?> c : compilerCls.getConstructors()) {
            Class<?>[] p = c.getParameterTypes();
            if (p.length == 3 && p[0].isInterface() && p[1].isInterface() && p[2] == String.class) {
                ctor = c;
                break;
            }
        }
        if (ctor == null) throw new IllegalStateException("no LTSCompiler(LTSInput, LTSOutput, String) constructor");
        Class<?> inputIf = ctor.getParameterTypes()[0];
        Class<?> outputIf = ctor.getParameterTypes()[1];

        String src = new String(Files.readAllBytes(spec.toPath()), StandardCharsets.UTF_8);
        Object input = Proxy.newProxyInstance(cl, new Class<?>[] {inputIf}, new Input(src));
        Object out = Proxy.newProxyInstance(cl, new Class<?>[] {outputIf}, output);
        String dir = spec.getAbsoluteFile().getParent();

        Object compiler;
        try {
            compiler = ctor.newInstance(input, out, dir);
            compilerCls.getMethod("compile").invoke(compiler);
        } catch (InvocationTargetException ite) {
            fail(result, "compile", ite.getCause(), src);
            return;
        }

        Map<String, Object> declared = declaredComposites(compilerCls, compiler);
        result.put("composites", new ArrayList<>(new TreeSet<>(declared.keySet())));
        if (list) {
            result.put("status", "ok");
            return;
        }
        result.put("composite", composite);
        // continueCompilation silently picks *some* composite for an unknown name.
        if (!declared.containsKey(composite)) {
            result.put("status", "error");
            Map<String, Object> e = new LinkedHashMap<>();
            e.put("type", "unknown_composite");
            e.put("message", "no composite named " + composite + " in " + spec.getName()
                    + "; declared composites: " + new TreeSet<>(declared.keySet()));
            result.put("error", e);
            return;
        }
        Object expr = declared.get(composite);
        result.put("flags", trueBooleanFields(expr));
        Object goal = fieldValue(expr, "goal");
        result.put("goal", goal == null ? null : String.valueOf(goal));

        Object cs;
        try {
            cs = compilerCls.getMethod("continueCompilation", String.class).invoke(compiler, composite);
        } catch (InvocationTargetException ite) {
            fail(result, "continueCompilation", ite.getCause(), src);
            return;
        }
        if (cs == null) {
            result.put("status", "error");
            Map<String, Object> e = new LinkedHashMap<>();
            e.put("type", "driver");
            e.put("message", "MTSA returned no composite state for " + composite);
            result.put("error", e);
            return;
        }
        Object csName = fieldValue(cs, "name");
        if (csName != null && !composite.equals(String.valueOf(csName))) {
            result.put("status", "error");
            Map<String, Object> e = new LinkedHashMap<>();
            e.put("type", "driver");
            e.put("message", "MTSA compiled " + csName + " instead of " + composite);
            result.put("error", e);
            return;
        }

        // The goal (with its controllable set) is attached by compose(); read it before
        // synthesis, which may replace or drop it.
        List<String> controllable = controllableActions(fieldValue(cs, "goal"));
        if (controllable != null) result.put("controllable", controllable);

        Method apply = staticMethod(dispatcherCls, "applyComposition", cs.getClass());
        try {
            apply.invoke(null, cs, out);
        } catch (InvocationTargetException ite) {
            fail(result, "applyComposition", ite.getCause(), src);
            // Fall through: a partial composition is still worth reporting if present.
        }
        if (!result.containsKey("status") && minimise && composition(cs) != null) {
            Method min = staticMethod(dispatcherCls, "minimise", cs.getClass());
            try {
                min.invoke(null, cs, out);
            } catch (InvocationTargetException ite) {
                fail(result, "minimise", ite.getCause(), src);
            }
        }
        Object lts = composition(cs);
        if (lts != null) result.put("lts", dumpLts(lts));
        if (!result.containsKey("status")) result.put("status", lts != null ? "ok" : "no_composition");
    }

    // ------------------------------------------------------------------ MTSA objects

    static Class<?> firstClass(ClassLoader cl, String[] names) {
        for (String n : names) {
            try {
                return Class.forName(n, false, cl);
            } catch (ClassNotFoundException | LinkageError e) {
                // try the next layout
            }
        }
        return null;
    }

    @SuppressWarnings("unchecked")
    static Map<String, Object> declaredComposites(Class<?> compilerCls, Object compiler) throws Exception {
        Object table;
        try {
            Method get = compilerCls.getMethod("getComposites");
            table = get.invoke(Modifier.isStatic(get.getModifiers()) ? null : compiler);
        } catch (NoSuchMethodException e) {
            table = fieldValue(compiler, "composites");  // static field in both known versions
        }
        Map<String, Object> m = new LinkedHashMap<>();
        if (table instanceof Map) {
            for (Map.Entry<Object, Object> en : ((Map<Object, Object>) table).entrySet())
                m.put(String.valueOf(en.getKey()), en.getValue());
        }
        return m;
    }

    static Method staticMethod(Class<?> cls, String name, Class<?> firstArg) {
        for (Method m : cls.getMethods()) {
            if (m.getName().equals(name) && Modifier.isStatic(m.getModifiers())
                    && m.getParameterCount() == 2 && m.getParameterTypes()[0].isAssignableFrom(firstArg)
                    && m.getReturnType() == void.class) {
                return m;
            }
        }
        throw new IllegalStateException("no static " + name + "(" + firstArg.getName() + ", LTSOutput) in "
                + cls.getName());
    }

    static List<String> controllableActions(Object goal) {
        if (goal == null) return null;
        try {
            Object acts = goal.getClass().getMethod("getControllableActions").invoke(goal);
            if (!(acts instanceof Iterable)) return null;
            TreeSet<String> names = new TreeSet<>();
            for (Object a : (Iterable<?>) acts) names.add(String.valueOf(a));
            return new ArrayList<>(names);
        } catch (Exception e) {
            return null;  // informational only
        }
    }

    static Object composition(Object cs) {
        return fieldValue(cs, "composition");
    }

    /** Reads a field of any visibility, searching superclasses; null if absent. */
    static Object fieldValue(Object o, String name) {
        for (Class<?> c = o.getClass(); c != null; c = c.getSuperclass()) {
            try {
                Field f = c.getDeclaredField(name);
                f.setAccessible(true);
                return f.get(o);
            } catch (NoSuchFieldException e) {
                // keep looking up the hierarchy
            } catch (Exception e) {
                return null;
            }
        }
        return null;
    }

    static List<String> trueBooleanFields(Object o) {
        List<String> names = new ArrayList<>();
        for (Class<?> c = o.getClass(); c != null && c != Object.class; c = c.getSuperclass()) {
            for (Field f : c.getDeclaredFields()) {
                if (f.getType() != boolean.class || Modifier.isStatic(f.getModifiers())) continue;
                try {
                    f.setAccessible(true);
                    if (f.getBoolean(o)) names.add(f.getName());
                } catch (Exception e) {
                    // unreadable flag: irrelevant for classification
                }
            }
        }
        Collections.sort(names);
        return names;
    }

    /** CompactState -> {name, states, alphabet, transitions[[s, label, t]]}; ERROR is -1. */
    static Map<String, Object> dumpLts(Object lts) throws Exception {
        String[] alphabet = (String[]) fieldValue(lts, "alphabet");
        Object[] states = (Object[]) fieldValue(lts, "states");
        Object max = fieldValue(lts, "maxStates");
        int n = max instanceof Integer ? (Integer) max : states.length;
        List<Object> trans = new ArrayList<>();
        for (int s = 0; s < n && s < states.length; s++) {
            // An EventState is a list (by event) of nondet chains (by target).
            for (Object p = states[s]; p != null; p = fieldValue(p, "list")) {
                for (Object q = p; q != null; q = fieldValue(q, "nondet")) {
                    int ev = (Integer) fieldValue(q, "event");
                    int next = (Integer) fieldValue(q, "next");
                    List<Object> t = new ArrayList<>();
                    t.add(s);
                    t.add(ev >= 0 && ev < alphabet.length ? alphabet[ev] : ("#" + ev));
                    t.add(next);
                    trans.add(t);
                }
            }
        }
        Map<String, Object> m = new LinkedHashMap<>();
        m.put("name", String.valueOf(fieldValue(lts, "name")));
        m.put("states", n);
        m.put("initial", 0);
        List<String> alpha = new ArrayList<>();
        if (alphabet != null) for (String a : alphabet) alpha.add(a);
        m.put("alphabet", alpha);
        m.put("transitions", trans);
        return m;
    }

    // ------------------------------------------------------------------ errors

    static Throwable unwrap(Throwable t) {
        while ((t instanceof InvocationTargetException || t instanceof ExceptionInInitializerError)
                && t.getCause() != null) t = t.getCause();
        return t;
    }

    static void fail(Map<String, Object> result, String phase, Throwable t, String src) {
        t = unwrap(t);
        result.put("status", "error");
        Map<String, Object> e = describe(t, src);
        e.put("phase", phase);
        result.put("error", e);
    }

    static Map<String, Object> describe(Throwable t, String src) {
        Map<String, Object> e = new LinkedHashMap<>();
        String cls = t.getClass().getName();
        boolean ltsException = t.getClass().getSimpleName().equals("LTSException");
        e.put("type", ltsException ? "mtsa" : "exception");
        e.put("exception", cls);
        e.put("message", t.getMessage());
        // LTSException.marker is the character offset of the error in the source.
        Object marker = ltsException ? fieldValue(t, "marker") : null;
        if (marker instanceof Integer && src != null) {
            int pos = Math.max(0, Math.min((Integer) marker, src.length()));
            int line = 1, col = 1;
            for (int i = 0; i < pos; i++) {
                if (src.charAt(i) == '\n') { line++; col = 1; } else col++;
            }
            e.put("offset", pos);
            e.put("line", line);
            e.put("column", col);
        }
        Throwable cause = t.getCause();
        if (cause != null && cause != t) e.put("cause", cause.getClass().getName() + ": " + cause.getMessage());
        StringWriter sw = new StringWriter();
        t.printStackTrace(new PrintWriter(sw));
        String[] st = sw.toString().split("\n");
        List<String> head = new ArrayList<>();
        for (int i = 0; i < st.length && i < 12; i++) head.add(st[i].replace("\t", "    ").trim());
        e.put("stack", head);
        return e;
    }

    // ------------------------------------------------------------------ JSON

    static String toJson(Object o) {
        StringBuilder b = new StringBuilder();
        json(o, b);
        return b.toString();
    }

    @SuppressWarnings("unchecked")
    static void json(Object o, StringBuilder b) {
        if (o == null) {
            b.append("null");
        } else if (o instanceof String) {
            quote((String) o, b);
        } else if (o instanceof Number || o instanceof Boolean) {
            b.append(o);
        } else if (o instanceof Map) {
            b.append('{');
            boolean first = true;
            for (Map.Entry<Object, Object> en : ((Map<Object, Object>) o).entrySet()) {
                if (!first) b.append(',');
                first = false;
                quote(String.valueOf(en.getKey()), b);
                b.append(':');
                json(en.getValue(), b);
            }
            b.append('}');
        } else if (o instanceof Iterable) {
            b.append('[');
            boolean first = true;
            for (Object x : (Iterable<Object>) o) {
                if (!first) b.append(',');
                first = false;
                json(x, b);
            }
            b.append(']');
        } else {
            quote(String.valueOf(o), b);
        }
    }

    static void quote(String s, StringBuilder b) {
        b.append('"');
        for (int i = 0; i < s.length(); i++) {
            char c = s.charAt(i);
            switch (c) {
                case '"': b.append("\\\""); break;
                case '\\': b.append("\\\\"); break;
                case '\n': b.append("\\n"); break;
                case '\r': b.append("\\r"); break;
                case '\t': b.append("\\t"); break;
                default:
                    if (c < 0x20) b.append(String.format("\\u%04x", (int) c));
                    else b.append(c);
            }
        }
        b.append('"');
    }
}
